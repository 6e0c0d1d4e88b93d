"""The operator's web page: live FPV and what an operator needs at a glance."""
