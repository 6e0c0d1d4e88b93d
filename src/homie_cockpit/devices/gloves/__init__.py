"""The operator's gloves: two boards, 15 Hall sensors each, to robot hand joint targets.

Modules, one job each:

- `channels`: the 15 channels (5 fingers × tip pitch, pad pitch, pad yaw) and the paper's
  per-channel angle ranges.
- `curve`: one channel's reading -> angle map: normalize between the open and closed
  readings, then a monotone exponential curve (the Hall sensors are not linear).
- `calibration`: open hand, fist and spread poses -> per-channel readings, stored as a
  versioned JSON per glove.
- `retarget`: glove flexion -> robot hand joints from a hand-profile table (`hands/*.toml`),
  so a new robot hand is a table, not code.
- `gloves`: both gloves' reader threads, calibrated, as one reading.
- `sensor`: the inverse, for emulators: a finger pose -> the counts a glove would send.
- `input`: the gloves behind the cockpit's `InputDevice` seam.
- `cli`: `homie-cockpit calibrate gloves` and `read gloves`.
"""
