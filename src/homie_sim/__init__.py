"""The simulated world: scenes, the G1 model locator, arm inverse kinematics, rendering.

The simulated robot backends, the video service's sim camera and `homie-robot rehearse`
stand on it; nothing here speaks Zenoh.
"""
