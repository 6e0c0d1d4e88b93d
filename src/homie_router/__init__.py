"""`homie-router`: a Zenoh router for a lab's robots, cockpits and viewers."""
