"""Everything that drives a robot over the wire, whoever is driving.

The frame and input interface (`frame`), the script format (`script`), the packet builder
(`packets`), the lease client (`lease_client`), the state watch and status line
(`status`), the command stage timestamps (`stages`) and the sender loop that ties them
together (`driver`). The cockpit (a person) and π_auto (a policy) both drive through it,
so a demonstration and an autonomous run travel the same path to the robot.
"""
