"""A fleet's router decides who may touch which robot: `homie-certs fleet` writes the
certificates and the access list, and an operator granted g1a to drive and g1b to watch
drives g1a, sees g1b, and can neither take g1b's lease nor move it."""

from __future__ import annotations

import time

import pytest

pytest.importorskip("cryptography", reason="homie-certs needs the cryptography package: pip install -e '.[security]'")

from homie_certs.fleet import load_fleet, make_fleet  # noqa: E402
from homie_common.session import SessionError  # noqa: E402
from tests.e2e.procs import Proc, StateRecorder, console_script  # noqa: E402
from tests.e2e.test_mtls import cockpit_run, send_unleased_commands  # noqa: E402
from tests.timing import scaled  # noqa: E402

pytestmark = pytest.mark.e2e

FLEET = """
router = {{ hosts = ["localhost"], port = {port}, listen = "127.0.0.1" }}
robots = ["g1a", "g1b"]
[operators.cockpit-a]
drive = ["g1a"]
watch = ["g1b"]
[operators.cockpit-b]
drive = ["g1b"]
"""


def client(port: int, robot: str, cfg, waiting_for: Proc) -> StateRecorder:
    """A state recorder through the router, retried while the router starts."""
    deadline = time.monotonic() + scaled(30)
    while True:
        try:
            return StateRecorder(port, robot, config_file=cfg)
        except SessionError:
            if time.monotonic() > deadline or waiting_for.p.poll() is not None:
                raise AssertionError("the router never accepted the TLS client: " + waiting_for.output()) from None
            time.sleep(0.3)


def test_an_operator_drives_its_robot_watches_another_and_cannot_touch_it(tmp_path, port):
    (tmp_path / "fleet.toml").write_text(FLEET.format(port=port))
    lab = tmp_path / "lab"
    make_fleet(load_fleet(tmp_path / "fleet.toml"), lab)
    router = Proc([console_script("homie-router"), "--zenoh-config", str(lab / "router.json5")], tmp_path / "router.log")
    robots = {r: Proc([console_script("homie-robot"), "--sim", "--robot", r, "--policy", "none", "--zenoh-config",
                       str(lab / f"robot-{r}.json5")], tmp_path / f"{r}.log") for r in ("g1a", "g1b")}
    recs: list[StateRecorder] = []
    try:
        g1b_truth = client(port, "g1b", lab / "cockpit-b.json5", router)  # g1b's own operator watches it
        a_sees_g1b = client(port, "g1b", lab / "cockpit-a.json5", router)
        a_sees_g1a = client(port, "g1a", lab / "cockpit-a.json5", router)
        recs += [g1b_truth, a_sees_g1b, a_sees_g1a]
        g1b_truth.wait_ready(robots["g1b"], timeout=60)
        assert a_sees_g1b.wait_ready(robots["g1b"], timeout=30)  # watching g1b is granted
        a_sees_g1a.wait_ready(robots["g1a"], timeout=30)
        # cockpit-a cannot take g1b's lease: its query never reaches g1b
        rc, out, _ = cockpit_run(tmp_path, lab / "cockpit-a.json5", "a-on-g1b", robot="g1b")
        assert rc == 3, out
        # nor move it: packets on g1b's command key from cockpit-a's session are dropped at the router
        send_unleased_commands(a_sees_g1b.session, "g1b")
        c = g1b_truth.latest().counters
        assert c["accepted"] == 0 and sum(c["rejected"].values()) == 0, c  # never reached its validation
        assert g1b_truth.latest().lease_holder is None
        # cockpit-a drives g1a, its own
        rc, out, stats = cockpit_run(tmp_path, lab / "cockpit-a.json5", "a-on-g1a", robot="g1a")
        assert rc == 0, out
        final = a_sees_g1a.wait_for(lambda s: s.counters["accepted"] > 0 and s.mode == "hold", timeout=5)
        assert final is not None and final.counters["accepted"] >= 0.99 * stats["sent"] > 100
        # and cockpit-b drives g1b, its own (the list is not simply closed)
        rc, out, stats = cockpit_run(tmp_path, lab / "cockpit-b.json5", "b-on-g1b", robot="g1b")
        assert rc == 0, out
        assert g1b_truth.wait_for(lambda s: s.counters["accepted"] > 0, timeout=5)
    finally:
        for rec in recs:
            rec.close()
        for proc in robots.values():
            proc.stop()
        router.stop()
