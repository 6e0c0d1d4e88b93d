"""homie-probe: measures every hop of the command path, from outside the processes it measures."""
