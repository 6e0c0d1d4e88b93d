"""The G1's own wire: its unitree_hg DDS messages (layouts, CRC), topics and transport, and
`homie-robot --sim --dds`, the simulator behind them. The real-robot backend
(`homie_robot.backends.unitree_g1`) and the DDS simulator share this package, so both ends
of the G1's protocol are one piece of code, tested against Unitree's SDK (docs/g1.md)."""
