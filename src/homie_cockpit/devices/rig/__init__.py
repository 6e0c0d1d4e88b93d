"""The whole cockpit rig: exoskeleton, gloves and pedals as one input, real or emulated.

Modules, one job each:

- `motion`: the emulators' motion script (what the operator's arms, fingers and feet do).
- `emulated`: every device's emulator started together, on ptys, moved by one script.
- `config`: which port and calibration each real device uses (a TOML file).
- `input`: `RigInput`, the three devices behind the cockpit's seam, each group's VALID
  bit set only while its device is healthy.
- `cli`: `homie-cockpit emulate` (all devices), `devices --json`, `calibrate|read gloves|pedals`.
"""
