"""The operator's page in a real browser: headless Chromium (Debian's) driven by Playwright."""

from __future__ import annotations

import http.server
import os
import re
import shutil
import threading
import time
from contextlib import contextmanager

import cv2
import numpy as np
import pytest

from tests.conftest import free_port
from tests.e2e.procs import Proc, StateRecorder, cockpit, console_script, robot
from tests.timing import scaled

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
pytestmark = [
    pytest.mark.e2e,
    pytest.mark.skipif(not os.path.exists(CHROMIUM), reason="needs Debian's chromium (installed by .ci/run)"),
]
sync_api = pytest.importorskip("playwright.sync_api", reason="needs playwright (the test extra)")
BROWSER_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                "--disable-background-networking", "--disable-component-update", "--disable-sync"]


@pytest.fixture
def stack(tmp_path, port):
    """A sim robot and a pattern video service on one Zenoh endpoint, plus a state recorder.

    The robot stands in its harness (`--policy none`): these tests are about the page, and
    a limp G1 in damping without one tips over if the engage comes late (seen on a loaded
    machine: the engage worked, then the fall detector put it back in damping).
    """
    r = robot(port, tmp_path / "robot.log", "--policy", "none")
    rec = StateRecorder(port)
    video = Proc([console_script("homie-video"), "--robot", "g1a", "--source", "pattern", "--connect",
                  f"tcp/127.0.0.1:{port}"], tmp_path / "video.log")
    try:
        rec.wait_ready(r)
        yield port, rec
    finally:
        video.stop()
        rec.close()
        r.stop()


def ms(seconds: float) -> float:
    """Playwright counts in milliseconds; waits scale with the machine (tests/timing.py)."""
    return scaled(seconds) * 1000


@pytest.fixture
def browser():
    sync_api.expect.set_options(timeout=ms(5))  # every expect() without its own timeout
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=BROWSER_ARGS)
        try:
            yield b
        finally:
            b.close()


TOKEN = "test-control-token"


def web_cockpit(tmp_path, port, script_text, name, *extra):
    script = tmp_path / f"{name}.txt"
    script.write_text(script_text)
    web_port = free_port()
    c = cockpit(port, tmp_path / f"{name}.log", "--input", "script", str(script), "--web", f"127.0.0.1:{web_port}",
                "--web-token", TOKEN, *extra)
    return c, web_port


def open_page(browser, web_port, token=TOKEN, viewport=None):
    """The page as the operator opens it: the address the cockpit printed, token in its fragment."""
    page = browser.new_page(viewport=viewport) if viewport else browser.new_page()
    for _ in range(50):  # the cockpit takes a moment to start serving
        try:
            page.goto(f"http://127.0.0.1:{web_port}/" + (f"#token={token}" if token else ""))
            return page
        except sync_api.Error:
            time.sleep(scaled(0.2))
    raise AssertionError(f"the operator page on port {web_port} never answered")


def element_image(page, selector):
    png = page.locator(selector).screenshot()
    return cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)


def test_page_shows_live_video_and_the_mode_follows_the_input(stack, browser, tmp_path):
    port, _ = stack
    c, web_port = web_cockpit(tmp_path, port, "0 left_arm=0,0,0,0,0,0,0\n8\n", "short")
    try:
        page = open_page(browser, web_port)
        sync_api.expect(page.locator("#mode")).to_have_text("teleop", timeout=ms(15))
        # while the 8 s script still drives: on a loaded machine the video checks below can outlast it
        sync_api.expect(page.locator("#lease")).to_contain_text("you")
        sync_api.expect(page.locator("#video")).to_be_visible(timeout=ms(10))
        first = element_image(page, "#video")
        time.sleep(scaled(0.5))
        second = element_image(page, "#video")
        # the FPV keeps its size while the side panel's text changes (it used to stretch with it)
        assert first.shape == second.shape, f"the video resized: {first.shape} then {second.shape}"
        assert first.std() > 10 and second.std() > 10, "video image is blank"
        assert np.abs(first.astype(int) - second.astype(int)).mean() > 1.0, "video image did not change"
        sync_api.expect(page.locator("#videostat")).to_contain_text("fps")
        sync_api.expect(page.locator("#videometa")).to_contain_text("ms old")  # on the picture: how old it is
        # The live figures: when the page painted each frame, and the command path hop by hop.
        sync_api.expect(page.locator("#videostat")).to_contain_text("capture→shown", timeout=ms(5))
        sync_api.expect(page.locator("#stages")).to_contain_text("device → PD target", timeout=ms(5))
        sync_api.expect(page.locator("#stages")).to_contain_text("every packet", timeout=ms(5))  # the robot's own figure
        status = page.request.get(f"http://127.0.0.1:{web_port}/status.json").json()
        shown, path = status["video"]["shown"], status["cockpit"]["command_path"]
        # Stages in order and adding up; how fast they are: bench/bench_video.py, bench/bench_stages.py.
        assert shown["n"] >= 1
        assert 0 < status["video"]["glass_to_decoded_ms"] <= shown["glass_to_shown_ms"]["p95"]
        hops = status["video"]["stages_ms"]
        assert hops["capture_to_encoded"] > 0 and sum(hops.values()) == pytest.approx(
            status["video"]["glass_to_decoded_ms"], abs=0.3)  # the hops add up to glass to decoded
        stages = path["stages_ms"]
        assert path["clock_offset_ms"] is not None  # one host, one clock: the legs then come out positive
        assert 0 < stages["sent_to_received"]["p50"] < stages["sample_to_applied"]["p50"]
        # The script ends at 8 s: the cockpit stops sending and the robot holds, then after 2 s
        # eases home; a page starved of CPU for those 2 s shows the second (seen beside a collection).
        sync_api.expect(page.locator("#mode")).to_have_text(re.compile(r"^(hold|home)$"), timeout=ms(15))
    finally:
        c.stop()


def test_estop_button_puts_the_robot_in_damping(stack, browser, tmp_path):
    port, rec = stack
    c, web_port = web_cockpit(tmp_path, port, "0 left_arm=0,0,0,0,0,0,0\n120\n", "long")
    try:
        page = open_page(browser, web_port)
        sync_api.expect(page.locator("#mode")).to_have_text("teleop", timeout=ms(15))
        page.click("#estop")
        sync_api.expect(page.locator("#mode")).to_have_text("damping", timeout=ms(5))
        # The ESTOP flag in the packets and the damp request on the lease channel race; either wins.
        assert rec.wait_for(lambda s: s.mode == "damping" and ("ESTOP" in s.reason or "requested by source" in s.reason),
                            timeout=2)
        page.click("#engage")
        # The button takes the robot out of damping. Whether the engage gate then lets it drive at
        # once depends on how far the limp arms sagged meanwhile (engage_blocked while they are more
        # than 0.5 rad from the commanded pose): on a loaded machine the engage comes later and they
        # sag further. The gate itself is tested in tests/robot/test_controller.py.
        sync_api.expect(page.locator("#mode")).to_have_text(re.compile(r"^(engaging|engage_blocked|teleop)$"),
                                                            timeout=ms(10))
        assert rec.wait_for(lambda s: s.mode in ("engaging", "engage_blocked", "teleop"), timeout=5)  # the robot too
    finally:
        c.stop()


def test_no_video_is_shown_as_such(tmp_path, port, browser):
    r = robot(port, tmp_path / "robot.log")
    rec = StateRecorder(port)
    try:
        rec.wait_ready(r)
        c, web_port = web_cockpit(tmp_path, port, "0 vx=0\n60\n", "novideo")
        try:
            page = open_page(browser, web_port)
            sync_api.expect(page.locator("#mode")).to_have_text("teleop", timeout=ms(15))
            sync_api.expect(page.locator("#novideo")).to_be_visible()
            sync_api.expect(page.locator("#novideo")).to_contain_text("No video")
            assert not page.locator("#video").is_visible()
        finally:
            c.stop()
    finally:
        rec.close()
        r.stop()


@contextmanager
def other_site():
    """Some other web site on this machine: a plain HTTP server with one page, on its own port."""
    class Page(http.server.BaseHTTPRequestHandler):
        def do_GET(self):  # noqa: N802 - the http.server API
            body = b"<html><body>another site</body></html>"
            self.send_response(200)
            self.send_header("Content-Type", "text/html")
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, *_args):
            pass

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Page)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}/"
    finally:
        server.shutdown()
        server.server_close()


def estop_in_view(page) -> tuple[bool, str]:
    """E-STOP wholly inside the window and the topmost element at its centre (not covered)."""
    return page.evaluate("""() => {
        const b = document.getElementById("estop").getBoundingClientRect();
        const inside = b.top >= 0 && b.left >= 0 && b.bottom <= innerHeight && b.right <= innerWidth && b.width > 0;
        const top = document.elementFromPoint(b.left + b.width / 2, b.top + b.height / 2);
        return [inside && top && top.id === "estop", `${b.left},${b.top},${b.right},${b.bottom} in ${innerWidth}x${innerHeight}`];
    }""")


@pytest.mark.parametrize("size", [(1280, 720), (1366, 768)])
def test_estop_outside_view_and_real_time_factor_are_in_view(stack, browser, tmp_path, size):
    port, _ = stack
    outside = Proc([console_script("homie-video"), "--robot", "g1a", "--source", "sim:outside", "--camera", "outside",
                    "--size", "320x240", "--fps", "5", "--connect", f"tcp/127.0.0.1:{port}"], tmp_path / "outside.log")
    c, web_port = web_cockpit(tmp_path, port, "0 left_arm=0,0,0,0,0,0,0\n120\n", "view")
    try:
        page = open_page(browser, web_port, viewport={"width": size[0], "height": size[1]})
        sync_api.expect(page.locator("#mode")).to_have_text("teleop", timeout=ms(15))
        ok, where = estop_in_view(page)
        assert ok, f"E-STOP not in view at {size}: {where}"
        page.evaluate("window.scrollTo(0, document.body.scrollHeight)")  # the side panel is taller than the window
        ok, where = estop_in_view(page)
        assert ok, f"E-STOP scrolled out of view at {size}: {where}"
        # The simulated robot's real-time factor, and its condition in words, in the bar beside E-STOP.
        sync_api.expect(page.locator("#rtf")).to_contain_text("x real time", timeout=ms(10))
        sync_api.expect(page.locator("#condition")).to_contain_text("standing")
        # The view from outside, rendered by a second homie-video from the same sim state.
        sync_api.expect(page.locator("#outside")).to_be_visible(timeout=ms(30))
        img = element_image(page, "#outsidevideo")
        assert img.std() > 10, "the outside view is blank"
    finally:
        c.stop()
        outside.stop()


def test_a_foreign_origin_cannot_open_the_websocket(stack, browser, tmp_path):
    port, _ = stack
    c, web_port = web_cockpit(tmp_path, port, "0 left_arm=0,0,0,0,0,0,0\n120\n", "origin")
    try:
        own = open_page(browser, web_port)
        sync_api.expect(own.locator("#mode")).to_have_text("teleop", timeout=ms(15))
        # Another site the operator has open scripts a websocket to the operator page, as the audit
        # did: the browser sends that site's Origin. The site is a real server on another local
        # port: Chromium stops a public site's request to 127.0.0.1 on its own (local network
        # access), before this server could show that it refuses it too.
        evil = browser.new_page()
        with other_site() as evil_url:
            evil.goto(evil_url)
            outcome = evil.evaluate("""(url) => new Promise((done) => {
                const ws = new WebSocket(url);
                ws.onopen = () => { ws.send(JSON.stringify({action: "estop"})); done("open"); };
                ws.onerror = () => done("error");
                setTimeout(() => done("timeout"), 5000);
            })""", f"ws://127.0.0.1:{web_port}/ws")
        assert outcome == "error"
        status = own.request.get(f"http://127.0.0.1:{web_port}/status.json").json()
        assert status["page"]["refused_origins"] >= 1
        assert status["robot"]["mode"] == "teleop"  # nothing the foreign page sent reached the robot
    finally:
        c.stop()


def test_control_actions_need_the_token(stack, browser, tmp_path):
    port, rec = stack
    c, web_port = web_cockpit(tmp_path, port, "0 left_arm=0,0,0,0,0,0,0\n120\n", "token", "--source-id", "4321")
    try:
        for token in (None, "not-the-token"):
            page = open_page(browser, web_port, token=token)
            sync_api.expect(page.locator("#mode")).to_have_text("teleop", timeout=ms(15))
            sync_api.expect(page.locator("#access")).to_contain_text("view only")
            sync_api.expect(page.locator("#release")).to_be_disabled()
            # A script on the page's own origin skips the disabled button: the server refuses it.
            reply = page.evaluate("""() => new Promise((done) => {
                const ws = new WebSocket(`ws://${location.host}/ws`);
                ws.onopen = () => ws.send(JSON.stringify({action: "release"}));
                ws.onmessage = (ev) => { const m = JSON.parse(ev.data); if (m.action === "release") done(m); };
            })""")
            assert not reply["ok"] and "no control token" in reply["reason"]
            page.close()
        status = browser.new_page().request.get(f"http://127.0.0.1:{web_port}/status.json").json()
        assert status["page"]["refused_actions"] == 2
        time.sleep(scaled(0.5))
        assert rec.latest().lease_holder == 4321 and rec.latest().mode == "teleop"  # still the cockpit's
        # With the token the same button works.
        page = open_page(browser, web_port)
        sync_api.expect(page.locator("#release")).to_be_enabled(timeout=ms(5))
        page.click("#release")
        sync_api.expect(page.locator("#result")).to_have_text("release: ok", timeout=ms(5))
        assert rec.wait_for(lambda s: s.lease_holder is None, timeout=scaled(5))
    finally:
        c.stop()


def test_driving_from_the_page_with_keys_and_a_gamepad(stack, browser, tmp_path):
    """`--input web`: the page's held keys and a gamepad's sticks are the pedals; let go, the robot stops."""
    port, rec = stack
    web_port = free_port()
    c = cockpit(port, tmp_path / "web-input.log", "--input", "web", "--web", f"127.0.0.1:{web_port}",
                "--web-token", TOKEN)
    try:
        page = open_page(browser, web_port)
        sync_api.expect(page.locator("#devices")).to_contain_text("web", timeout=ms(15))
        page.locator("body").click()  # focus
        page.keyboard.down("w")
        page.keyboard.down("a")
        walking = rec.wait_for(lambda s: s.mode == "teleop" and s.loco[0] > 0.4 and s.loco[2] > 0.4, timeout=15)
        assert walking is not None, f"{rec.latest().mode} {rec.latest().loco}\n{c.output()}"
        sync_api.expect(page.locator("#devices")).to_contain_text("live")
        page.keyboard.up("w")
        page.keyboard.up("a")
        assert rec.wait_for(lambda s: abs(s.loco[0]) < 1e-6 and abs(s.loco[2]) < 1e-6, timeout=5)
        # Keys typed into the robot picker choose a robot; they do not drive.
        page.evaluate("() => { document.getElementById('picker').hidden = false; document.getElementById('robots').focus(); }")
        n = len(rec.snapshot())
        page.keyboard.down("w")
        time.sleep(scaled(1.0))
        page.keyboard.up("w")
        typed = rec.snapshot()[n:]
        assert len(typed) > 10 and max(s.loco[0] for s in typed) < 1e-6, [s.loco[0] for s in typed]
        page.locator("body").click()
        # A gamepad (the Gamepad API, faked in the page: no pad is plugged into a CI runner):
        # left stick pushed forward, right stick to the right.
        page.evaluate("""() => { navigator.getGamepads = () => [{ axes: [0, -1, 0.8, 0],
                                  buttons: Array.from({ length: 8 }, () => ({ value: 0 })) }]; }""")
        gp = rec.wait_for(lambda s: s.loco[0] > 0.5 and s.loco[2] < -0.3, timeout=10)
        assert gp is not None, rec.latest().loco
        # The page goes quiet (a closed tab): within half a second the cockpit lets go of the pedals.
        page.close()
        assert rec.wait_for(lambda s: abs(s.loco[0]) < 1e-6 and abs(s.loco[2]) < 1e-6, timeout=5)
    finally:
        c.stop()


def test_the_robot_picker_lists_the_robots_and_moves_the_cockpit_to_another(tmp_path, port, browser):
    """Two robots on the wire: the page lists both; choosing g1b releases g1a (it holds) and
    Take control then takes g1b's lease, whose robot accepts this cockpit's packets."""
    kin = ["--backend", "kinematic"]
    a = Proc([console_script("homie-robot"), *kin, "--robot", "g1a", "--listen", f"tcp/127.0.0.1:{port}"],
             tmp_path / "g1a.log")
    b = Proc([console_script("homie-robot"), *kin, "--robot", "g1b", "--connect", f"tcp/127.0.0.1:{port}"],
             tmp_path / "g1b.log")
    rec_a, rec_b = StateRecorder(port, "g1a"), StateRecorder(port, "g1b")
    c = None
    try:
        rec_a.wait_ready(a)
        rec_b.wait_ready(b)
        c, web_port = web_cockpit(tmp_path, port, f"0 {rec_a.arm_pose()}\n120\n", "picker")
        page = open_page(browser, web_port)
        sync_api.expect(page.locator("#lease")).to_contain_text("you", timeout=ms(20))
        picker = page.locator("#robots")
        sync_api.expect(picker.locator("option")).to_have_count(2, timeout=ms(15))
        sync_api.expect(picker.locator("option[value=g1b]")).to_contain_text("lease free")
        sync_api.expect(picker).to_have_value("g1a")
        picker.select_option("g1b")
        sync_api.expect(page.locator("#result")).to_contain_text("switch: ok", timeout=ms(10))
        sync_api.expect(page.locator("#robot-name")).to_have_text("g1b")
        sync_api.expect(page.locator("#lease")).to_contain_text("free")  # g1b's: nothing taken yet
        deadline = time.monotonic() + scaled(5)
        while rec_a.latest().lease_holder is not None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert rec_a.latest().lease_holder is None, "the lease on g1a was not released by the switch"
        page.locator("#take").click()
        sync_api.expect(page.locator("#lease")).to_contain_text("you", timeout=ms(10))
        accepted = (rec_b.latest().counters or {}).get("accepted", 0)
        deadline = time.monotonic() + scaled(5)
        while (rec_b.latest().counters or {}).get("accepted", 0) <= accepted + 20 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert (rec_b.latest().counters or {}).get("accepted", 0) > accepted + 20, "g1b accepted nothing from the page"
        holder_b = rec_b.latest().lease_holder
        assert holder_b is not None and rec_a.latest().lease_holder is None
        a_accepted = (rec_a.latest().counters or {}).get("accepted", 0)
        time.sleep(scaled(0.5))
        assert (rec_a.latest().counters or {}).get("accepted", 0) == a_accepted, "g1a still takes this cockpit's packets"
    finally:
        if c is not None:
            c.stop()
        rec_a.close(), rec_b.close()
        b.stop(), a.stop()
