"""homie-train-loco: HOMIE's π_loco recipe (curriculum, r_knee, symmetry) in vectorized MuJoCo."""
