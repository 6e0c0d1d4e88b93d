"""homie-cockpit: the operator side."""
