"""homie_certs: a small certificate authority for a lab's robots and cockpits (mTLS)."""
