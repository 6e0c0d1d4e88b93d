"""The pedal box: three potentiometer pedals and two direction buttons, to C_t = [vx, 0, yaw_rate, h].

Modules, one job each:

- `mapping`: calibrated travel, dead zones, a low-pass, and the direction toggles that
  only act while their pedal is released; the command within the robot's limits.
- `calibration`: rest and full-press readings per pedal, stored as a versioned JSON.
- `pedals`: the board's reader thread feeding every frame through the mapping.
- `sensor`: the inverse, for emulators: pedal presses and buttons -> the frame's values.
"""
