"""π_loco: running HOMIE-format locomotion checkpoints in the robot's control loop."""
