"""Publisher QoS presets of docs/protocol.md, in one place so no process picks its own."""

from __future__ import annotations

from dataclasses import dataclass

import zenoh


@dataclass(frozen=True)
class QoS:
    priority: zenoh.Priority
    congestion_control: zenoh.CongestionControl
    express: bool
    reliability: zenoh.Reliability | None = None  # None: Zenoh's default (reliable)

    def publisher(self, session: zenoh.Session, key: str) -> zenoh.Publisher:
        extra = {} if self.reliability is None else {"reliability": self.reliability}
        return session.declare_publisher(
            key,
            priority=self.priority,
            congestion_control=self.congestion_control,
            express=self.express,
            **extra,
        )


# A late command is worth nothing and a blocked sender is dangerous: express, top, DROP.
# Best effort, so a `rel=0` UDP link (deploy/zenoh/*udp*) carries it; set-points supersede
# each other and the robot's watchdog covers losses.
COMMAND = QoS(zenoh.Priority.REAL_TIME, zenoh.CongestionControl.DROP, True, zenoh.Reliability.BEST_EFFORT)
# State feeds the operator's display and latency probes; it must not wait behind video.
STATE = QoS(zenoh.Priority.INTERACTIVE_HIGH, zenoh.CongestionControl.DROP, True)
# Video is the bulk stream: lower priority, DROP, batched.
VIDEO = QoS(zenoh.Priority.DATA_LOW, zenoh.CongestionControl.DROP, False)
