"""What every homie process shares: the wire contract, sessions, robot profiles, loops."""

__version__ = "0.1.0"
