"""The exoskeleton arms: 14 DYNAMIXEL XL330-M288-T servos on one or two U2D2 buses.

Modules, one job each:

- `protocol`: Protocol 2.0 framing (CRC-16, byte stuffing, packet builders, a stream parser).
- `control_table`: the XL330 control-table subset a servo keeps, with its access rules.
- `wire`: when reply bytes reach the host, given baud, Return Delay Time and the USB
  latency timer.
- `emulator`: a chain of servos on a pseudo-terminal, answering the real SDK byte for byte.
- `motion`: what the emulated arms do (joint angles through a horn model to raw counts).
- `angles`: the angle formula q = s·(p + n·π/2) + τ and the start-pose check.
- `errors`: the errors the operator sees, each naming the servo, bus or joint.
- `port`: the SDK port, made to wait in `select` instead of spinning a core.
- `bus`: one reader thread per bus, with diagnosis (silent servo, wrong baud, lost bus).
- `exo`: `ExoArms`, the 14 joint angles in the G1 arm order.
- `servo_setup`: Return Delay Time 0 and a new baud on every servo; the latency-timer note.
- `calibration`: solve n and s per joint from two known poses, store them, check at start.
- `input`: `ExoArms` behind the cockpit's `InputDevice` seam.
- `cli`: the `emulate`, `setup`, `calibrate` and `read` entry points.
"""
