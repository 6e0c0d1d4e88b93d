"""homie_policy: recording demonstrations (and, later, π_auto trained on them)."""
