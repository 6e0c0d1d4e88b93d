"""A lab's fleet from one file: every certificate, the router's access list, each client's config.

    # fleet.toml
    router = { hosts = ["router.lab", "10.0.0.1"], port = 7447 }   # listen = "0.0.0.0" (default)
    robots = ["g1a", "g1b"]
    [operators.cockpit-a]      # a certificate common name
    drive = ["g1a"]            # may take g1a's lease and send it commands (and watch it)
    watch = ["g1b"]            # may see g1b's state, video and who is alive; nothing more
    [cameras.camera-g1a]
    robot = "g1a"              # may publish g1a's video

`homie-certs fleet fleet.toml --out DIR` issues what is missing (the CA, the router's
certificate for its hosts, `robot-<id>` per robot, one per operator and camera) and writes
`router.json5` (the router: mutual TLS, and an access list that is deny-by-default) and one
`<name>.json5` per client (robot, operator, camera), which dials the router with its own
certificate. The router enforces the list at the only place every message passes: an
operator's packets for a robot it may not drive, its lease queries and its liveliness
token there are dropped on the way in, and a robot's state goes out only to who may watch
it. homie's lease still decides which of the permitted operators drives.
"""

from __future__ import annotations

import json
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from homie_common.keys import check_id

DECLARE = ["declare_subscriber", "declare_queryable", "declare_liveliness_subscriber", "liveliness_query"]


@dataclass
class Operator:
    drive: list[str] = field(default_factory=list)
    watch: list[str] = field(default_factory=list)


@dataclass
class Fleet:
    robots: list[str]
    operators: dict[str, Operator]
    cameras: dict[str, str]  # camera name -> its robot
    router_hosts: list[str] = field(default_factory=lambda: ["localhost"])  # names clients dial it by
    port: int = 7447
    listen_host: str = "0.0.0.0"  # the address the router listens on

    def names(self) -> list[str]:
        return [robot_cert(r) for r in self.robots] + list(self.operators) + list(self.cameras)


def robot_cert(robot: str) -> str:
    return f"robot-{robot}"


class FleetError(ValueError):
    pass


def load_fleet(path: Path) -> Fleet:
    try:
        raw = tomllib.loads(Path(path).read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise FleetError(f"{path}: {exc}") from None
    robots = [check_id("robot", r) for r in raw.get("robots", [])]
    if not robots:
        raise FleetError(f"{path}: no robots (robots = [\"g1a\", ...])")
    ops = {}
    for name, o in raw.get("operators", {}).items():
        op = Operator(list(o.get("drive", [])), list(o.get("watch", [])))
        for r in op.drive + op.watch:
            if r not in robots:
                raise FleetError(f"{path}: operator {name} names robot {r!r}, which is not in robots ({', '.join(robots)})")
        ops[name] = op
    cams = {}
    for name, c in raw.get("cameras", {}).items():
        if c.get("robot") not in robots:
            raise FleetError(f"{path}: camera {name} needs robot = one of {', '.join(robots)}")
        cams[name] = c["robot"]
    router = raw.get("router", {})
    fleet = Fleet(robots, ops, cams, list(router.get("hosts", ["localhost"])), int(router.get("port", 7447)),
                  str(router.get("listen", "0.0.0.0")))
    names = fleet.names()
    if len(set(names)) != len(names):
        raise FleetError(f"{path}: a certificate name is used twice: {', '.join(sorted(names))}")
    return fleet


def _rule(rule_id: str, flow: str, messages: list[str], keys: list[str]) -> dict:
    return {"id": rule_id, "permission": "allow", "flows": [flow], "messages": messages, "key_exprs": keys}


def access_control(fleet: Fleet) -> dict:
    """Zenoh's access_control section for the router."""
    rules = [_rule("declare", "ingress", DECLARE, ["homie/**"]) | {"flows": ["ingress", "egress"]}]
    for r in fleet.robots:
        p = f"homie/{r}"
        rules += [
            # the robot itself: its state out, its lease answered, commands and lease queries in
            _rule(f"{r}-robot-in", "ingress", ["put", "delete"], [f"{p}/state", f"{p}/sim/state", f"{p}/lease/events"]),
            _rule(f"{r}-robot-reply", "ingress", ["reply"], [f"{p}/lease"]),
            _rule(f"{r}-robot-token", "ingress", ["liveliness_token"], [f"{p}/alive/robot/**"]),
            _rule(f"{r}-robot-out", "egress", ["put"], [f"{p}/cmd"]),
            _rule(f"{r}-robot-query", "egress", ["query"], [f"{p}/lease"]),
            # a driver: commands, lease queries and its cockpit token in, the lease's answers out
            _rule(f"{r}-drive-in", "ingress", ["put"], [f"{p}/cmd"]),
            _rule(f"{r}-drive-query", "ingress", ["query"], [f"{p}/lease"]),
            _rule(f"{r}-drive-token", "ingress", ["liveliness_token"], [f"{p}/alive/cockpit/**"]),
            _rule(f"{r}-drive-reply", "egress", ["reply"], [f"{p}/lease"]),
            # a watcher (and a driver, and the robot, which sees who is alive): what the robot shows
            _rule(f"{r}-watch", "egress", ["put", "delete"],
                  [f"{p}/state", f"{p}/sim/state", f"{p}/lease/events", f"{p}/video/**"]),
            _rule(f"{r}-seen", "egress", ["liveliness_token"], [f"{p}/alive/**"]),
            # a camera: the robot's video in
            _rule(f"{r}-film", "ingress", ["put"], [f"{p}/video/**"]),
            _rule(f"{r}-film-token", "ingress", ["liveliness_token"], [f"{p}/alive/video/**"]),
        ]
    subjects = [{"id": n, "cert_common_names": [n]} for n in fleet.names()]
    policies = []
    for r in fleet.robots:
        policies.append({"subjects": [robot_cert(r)], "rules": ["declare", f"{r}-robot-in", f"{r}-robot-reply",
                                                                f"{r}-robot-token", f"{r}-robot-out",
                                                                f"{r}-robot-query", f"{r}-seen"]})
    for name, op in fleet.operators.items():
        granted = ["declare"]
        for r in op.drive:
            granted += [f"{r}-drive-in", f"{r}-drive-query", f"{r}-drive-token", f"{r}-drive-reply", f"{r}-watch",
                        f"{r}-seen"]
        for r in op.watch:
            granted += [f"{r}-watch", f"{r}-seen"]
        policies.append({"subjects": [name], "rules": granted})
    for name, r in fleet.cameras.items():
        policies.append({"subjects": [name], "rules": ["declare", f"{r}-film", f"{r}-film-token"]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects, "policies": policies}


def _tls(certs: Path, name: str, side: str) -> dict:
    return {"root_ca_certificate": str(certs / "ca.pem"), "enable_mtls": True,
            f"{side}_certificate": str(certs / f"{name}.pem"), f"{side}_private_key": str(certs / f"{name}.key")}


def router_config(fleet: Fleet, certs: Path) -> dict:
    return {"mode": "router", "listen": {"endpoints": [f"tls/{fleet.listen_host}:{fleet.port}"]},
            "scouting": {"multicast": {"enabled": False}},
            "transport": {"link": {"tx": {"lease": 1000}, "tls": _tls(certs, "router", "listen")}},
            "access_control": access_control(fleet)}


def client_config(fleet: Fleet, certs: Path, name: str) -> dict:
    return {"mode": "client", "connect": {"endpoints": [f"tls/{fleet.router_hosts[0]}:{fleet.port}"]},
            "scouting": {"multicast": {"enabled": False}},
            "transport": {"link": {"tx": {"lease": 1000}, "tls": _tls(certs, name, "connect")}}}


def make_fleet(fleet: Fleet, out: Path) -> list[Path]:
    """Certificates that are missing, the router's config and each client's, in `out`."""
    from homie_certs.ca import init_ca, issue

    out = Path(out)
    written: list[Path] = []
    if not (out / "ca.pem").is_file():
        written.append(init_ca(out).cert)
    for name, hosts in [("router", fleet.router_hosts)] + [(n, []) for n in fleet.names()]:
        if not (out / f"{name}.pem").is_file():
            written.append(issue(out, name, hosts).cert)
    configs = {"router": router_config(fleet, out), **{n: client_config(fleet, out, n) for n in fleet.names()}}
    for name, cfg in configs.items():
        path = out / f"{name}.json5"
        path.write_text(f"// written by homie-certs fleet: edit the fleet file, not this\n{json.dumps(cfg, indent=1)}\n")
        written.append(path)
    return written
