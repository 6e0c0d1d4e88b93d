"""homie-robot: the only arbiter of what the robot's motors do."""
