"""The mutual-TLS deploy pair: a cockpit with a certificate from the lab's CA drives the
robot; one without a certificate, or with one from another CA, never reaches it."""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import pytest

pytest.importorskip("cryptography", reason="homie-certs needs the security extra")

from homie_certs.ca import init_ca, issue  # noqa: E402
from homie_common.keys import RobotKeys  # noqa: E402
from homie_common.packet import ALL_VALID, CommandPacket, encode  # noqa: E402
from homie_common.session import SessionError  # noqa: E402
from tests.e2e.procs import Proc, StateRecorder, console_script  # noqa: E402
from tests.timing import scaled

pytestmark = pytest.mark.e2e
DEPLOY = Path(__file__).parents[2] / "deploy" / "zenoh"


def localize(name: str, dst: Path, port: int, certs: Path, cockpit: str = "cockpit-a") -> Path:
    text = (DEPLOY / name).read_text().replace("/etc/homie/certs/", f"{certs}/")
    text = text.replace("robot.local", "localhost").replace("0.0.0.0", "127.0.0.1").replace(":7447", f":{port}")
    dst.write_text(text.replace("cockpit-a.", f"{cockpit}."))
    return dst


@pytest.fixture
def certs(tmp_path):
    lab, other = tmp_path / "lab", tmp_path / "other"
    init_ca(lab)
    issue(lab, "robot-g1a", ["localhost", "127.0.0.1"])
    issue(lab, "cockpit-a")
    issue(lab, "recorder")  # the test's own state watcher
    init_ca(other)
    issue(other, "cockpit-x")  # a certificate, but not from the lab's CA
    (lab / "cockpit-x.pem").write_bytes((other / "cockpit-x.pem").read_bytes())
    (lab / "cockpit-x.key").write_bytes((other / "cockpit-x.key").read_bytes())
    return lab


def watcher(robot: Proc, port: int, cfg: Path) -> StateRecorder:
    """A client session opens only once the robot listens: retry while it starts."""
    deadline = time.monotonic() + scaled(30)
    while True:
        try:
            return StateRecorder(port, config_file=cfg)
        except SessionError:
            if time.monotonic() > deadline or robot.p.poll() is not None:
                robot.stop()
                raise AssertionError("robot never accepted the TLS client: " + robot.output()) from None
            time.sleep(0.3)


def cockpit_run(tmp_path, cfg: Path, name: str, robot: str = "g1a") -> tuple[int, str, dict | None]:
    script = tmp_path / "s.txt"
    script.write_text("0 left_arm=0,0,0,0.3,0,0,0\n2\n")
    stats = tmp_path / f"{name}.json"
    c = Proc([console_script("homie-cockpit"), "--zenoh-config", str(cfg), "--robot", robot, "--input", "script",
              str(script), "--lease-wait", "3", "--json", str(stats)], tmp_path / f"{name}.log")
    rc = c.wait(timeout=40)
    return rc, c.output(), json.loads(stats.read_text()) if stats.exists() else None


def send_unleased_commands(session, robot: str, n: int = 50) -> None:
    """`n` valid-looking command packets on `robot`'s key from `session`, then long enough for
    them to have arrived, were they let through."""
    packet = encode(CommandPacket(flags=int(ALL_VALID), source_id=77, lease_epoch=0, seq=1, t_send_ns=time.time_ns(),
                                  loco=(0.0, 0.0, 0.0, 0.74)))
    pub = session.declare_publisher(RobotKeys(robot).cmd)
    for _ in range(n):
        pub.put(packet)
        time.sleep(0.005)
    time.sleep(scaled(0.5))


def test_only_certificates_from_the_lab_ca_reach_the_robot(tmp_path, port, certs):
    robot_cfg = localize("robot-mtls.json5", tmp_path / "robot.json5", port, certs)
    robot = Proc([console_script("homie-robot"), "--sim", "--zenoh-config", str(robot_cfg)], tmp_path / "robot.log")
    watcher_cfg = localize("cockpit-mtls.json5", tmp_path / "watch.json5", port, certs, "recorder")
    rec = watcher(robot, port, watcher_cfg)
    try:
        rec.wait_ready(robot)
        good = localize("cockpit-mtls.json5", tmp_path / "good.json5", port, certs)
        rc, out, stats = cockpit_run(tmp_path, good, "good")
        assert rc == 0, out
        final = rec.wait_for(lambda s: s.mode == "hold" and s.counters["accepted"] > 0, timeout=3)
        assert final is not None and final.counters["accepted"] >= 0.99 * stats["sent"]
        assert {link["dst"].split("/")[0] for link in stats["links"]} == {"tls"}

        foreign = localize("cockpit-mtls.json5", tmp_path / "foreign.json5", port, certs, "cockpit-x")
        rc, out, _ = cockpit_run(tmp_path, foreign, "foreign")
        assert rc != 0, out

        no_cert = tmp_path / "nocert.json5"
        no_cert.write_text(good.read_text().replace("enable_mtls: true,", "enable_mtls: false,")
                           .replace(f'connect_certificate: "{certs}/cockpit-a.pem",', "")
                           .replace(f'connect_private_key: "{certs}/cockpit-a.key",', ""))
        rc, out, _ = cockpit_run(tmp_path, no_cert, "nocert")
        assert rc != 0, out
        assert rec.latest().counters["accepted"] == final.counters["accepted"]  # nothing more got in
    finally:
        rec.close()
        robot.stop()


def test_access_control_lets_operators_drive_and_viewers_only_watch(tmp_path, port, certs):
    issue(certs, "viewer-b")
    robot_cfg = localize("robot-mtls-acl.json5", tmp_path / "robot.json5", port, certs)
    robot = Proc([console_script("homie-robot"), "--sim", "--zenoh-config", str(robot_cfg)], tmp_path / "robot.log")
    viewer_cfg = localize("cockpit-mtls.json5", tmp_path / "viewer.json5", port, certs, "viewer-b")
    rec = watcher(robot, port, viewer_cfg)  # a viewer sees the state
    try:
        rec.wait_ready(robot)
        rc, out, _ = cockpit_run(tmp_path, viewer_cfg, "viewer")
        assert rc == 3, out  # its lease request never reaches the robot: no answer
        send_unleased_commands(rec.session, "g1a")
        c = rec.latest().counters
        assert c["accepted"] == 0 and sum(c["rejected"].values()) == 0  # dropped before validation
        # Nor does a state message it forges reach anyone: state comes only from the robot itself.
        forger = watcher(robot, port, viewer_cfg)
        try:
            fake = dataclasses.replace(rec.latest(), mode="estop", t_ns=12345)  # a copy: rec's own stays as it came
            state_pub = forger.session.declare_publisher(RobotKeys("g1a").state)
            for _ in range(50):
                state_pub.put(fake.to_bytes())
                time.sleep(0.005)
            time.sleep(scaled(0.5))
            assert any(s.t_ns == 12345 for s in forger.snapshot())  # it did send them (and heard itself)
            assert all(s.t_ns != 12345 for s in rec.snapshot()), "a viewer's forged state reached another viewer"
        finally:
            forger.close()
        # While the operator drives, the viewer hears none of its packets nor its lease traffic.
        overheard: list[str] = []
        spies = [rec.session.declare_subscriber(RobotKeys("g1a").cmd, lambda s: overheard.append("cmd")),
                 rec.session.declare_subscriber("homie/g1a/lease", lambda s: overheard.append("lease"))]
        good = localize("cockpit-mtls.json5", tmp_path / "good.json5", port, certs)
        rc, out, stats = cockpit_run(tmp_path, good, "operator")
        assert rc == 0, out
        final = rec.wait_for(lambda s: s.mode == "hold" and s.counters["accepted"] > 0, timeout=3)
        assert final is not None and final.counters["accepted"] >= 0.99 * stats["sent"]
        assert stats["sent"] > 100 and overheard == [], overheard[:5]
        for spy in spies:
            spy.undeclare()
    finally:
        rec.close()
        robot.stop()
