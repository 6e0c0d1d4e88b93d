"""Typed configuration of homie's DDS side of the G1: where its defaults live."""

from __future__ import annotations

from dataclasses import dataclass, field

from homie_cli.options import opt

MODE_MACHINE_SIM = 5  # the G1 type byte the simulated G1 reports; a real G1 says its own and a controller echoes it


@dataclass
class DdsConfig:
    interface: str | None = field(default=None, metadata=opt(
        "the network interface on the G1's network (lo: this machine; none: CycloneDDS chooses)",
        flag="--dds-interface", metavar="IFACE"))
    domain: int = field(default=0, metadata=opt("DDS domain id (the G1 uses 0)", flag="--dds-domain", metavar="ID"))
    state_timeout_s: float = field(default=2.0, metadata=opt(
        "unitree: give up at start-up without a first rt/lowstate after this long", flag="--lowstate-timeout", unit="s"))
    hold_after_s: float = field(default=0.05, metadata=opt(
        "unitree: no rt/lowstate this long: keep sending the last command the robot answered (hold)",
        flag="--lowstate-hold-ms", unit="ms", scale=1000.0))
    damp_after_s: float = field(default=0.5, metadata=opt(
        "unitree: no rt/lowstate this long: damping (kp 0, kd on), latched like every damping",
        flag="--lowstate-damp-ms", unit="ms", scale=1000.0))
    mode_machine: int = MODE_MACHINE_SIM  # --sim --dds: the value reported in rt/lowstate
    hang_s: float = field(default=1.0, metadata=opt(
        "--sim --dds: the harness holds the robot until rt/lowcmd has driven it this long (a G1 on its gantry); "
        "with --harness it never lets go", flag="--dds-hang", unit="s"))
    json: str | None = field(default=None, metadata=opt(
        "--sim --dds: at exit, write the counters and where the pelvis went to this JSON file",
        flag="--dds-json", metavar="FILE"))
    trace: bool = field(default=False, metadata=opt(
        "--sim --dds: also record in --dds-json when each rt/lowstate left and each rt/lowcmd was taken "
        "(bench/bench_g1_dds.py)", flag="--dds-trace"))

    def __post_init__(self) -> None:
        if not 0 <= self.domain <= 232:
            raise ValueError(f"--dds-domain must be 0-232, got {self.domain}")
        if not 0 < self.hold_after_s < self.damp_after_s:
            raise ValueError(f"lowstate watchdog: hold ({self.hold_after_s * 1e3:g} ms) must come before damping "
                             f"({self.damp_after_s * 1e3:g} ms)")
