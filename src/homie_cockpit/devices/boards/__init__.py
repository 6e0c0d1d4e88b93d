"""The glove and pedal microcontroller boards: one binary framing, one reader, one emulator.

Modules, one job each:

- `framing`: the frame of docs/devices.md §4.2 (`A5 5A type seq len payload CRC-16`), an
  encoder and an incremental decoder that never raises and counts what it drops.
- `reader`: one thread per board: pyserial, the decoder, the latest frame, rates, health,
  and reopening a board that disappeared.
- `emulator`: boards on pseudo-terminals streaming the exact bytes at their rates, with
  optional bit flips and garbage.
"""
