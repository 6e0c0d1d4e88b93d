"""`homie-cockpit --web HOST:PORT`: an aiohttp server in its own thread.

One websocket per page: the server pushes a JSON status ten times a second and every new
video frame as a binary message (the JPEG as received, latest only: a slow browser
skips frames, it never queues them); the page sends actions (take, release, engage,
standup, estop, switch) that call the `Driver`. Static files only, no JavaScript build step.

The robot picker: a thread asks every few seconds which robots answer (their liveliness
tokens, `homie-cockpit robots`), and the page lists them with mode and lease holder;
choosing one releases the lease on the current robot (it holds) and points the cockpit
and its video at the other, where nothing is sent until Take control.

Who may press the buttons: a websocket whose Origin is not this page's own is refused at
the handshake (any other web page the operator has open could otherwise script one), and
every control action but E-STOP needs the control token drawn at start. The token
travels in the printed address's fragment (`/#token=...`), which a browser never sends to
a server, and reaches this server once per websocket as its first message; it is never
in a URL a log could keep. E-STOP needs no token, as the robot's `damp` needs no lease:
anyone watching may stop the robot.
"""

from __future__ import annotations

import asyncio
import hmac
import ipaddress
import json
import logging
import secrets
import threading
import time
from importlib import resources
from collections.abc import Callable
from typing import Any, Protocol

from aiohttp import WSMsgType, web

from homie_drive.driver import Driver
from homie_cockpit.web.config import NO_TOKEN, RANDOM_TOKEN, WebConfig
from homie_cockpit.web.shown import ShownLog
from homie_common.keys import check_id
from homie_common.state import RTF_WARN_BELOW, gravity_xy, realtime_note, rejections

log = logging.getLogger("homie.cockpit.web")
NO_VIDEO_AFTER_S = 1.0  # a frame older than this is "no video", never shown as if live
LYING_GRAVITY_XY = 0.8  # the robot's own fall threshold: tilted past it, the robot lies on the floor
CONTROL_ACTIONS = ("take", "release", "engage", "standup", "drive", "switch")  # the ones that need the token
DISCOVER_EVERY_S = 3.0  # how often the robot picker's list is refreshed


class FrameSource(Protocol):
    """What the page needs from a video receiver (homie_common.video.VideoReceiver)."""

    corrupt: int

    def latest(self) -> Any: ...

    def fps(self) -> float: ...


def parse_host_port(text: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"--web needs HOST:PORT (e.g. 127.0.0.1:8080), got {text!r}")
    return host, int(port)


def condition(s) -> str:
    """The robot's own condition in words, as the operator needs it: can it be driven, and if not, what to do."""
    lying = len(s.imu_quat) == 4 and gravity_xy(s.imu_quat) > LYING_GRAVITY_XY
    if s.mode in ("damping", "fallen", "estop"):
        return "lying on the floor: press Stand up (simulation) or stand it up by hand" if lying else \
            "limp (damping): press Engage to drive again"
    if lying:
        return "lying on the floor"
    if s.mode == "engage_blocked":
        return "standing; engage refused: match the robot's arm pose"
    h = s.loco[3] if len(s.loco) == 4 else float("nan")
    moving = len(s.loco) == 4 and (abs(s.loco[0]) > 0.05 or abs(s.loco[1]) > 0.05 or abs(s.loco[2]) > 0.05)
    posture = "squatting" if h < 0.65 else "standing"
    return f"{posture}{', walking' if moving else ''} (pelvis {s.base_height:.2f} m)"


def robot_status(cockpit: Driver) -> dict | None:
    s = cockpit.watch.poll()  # the sender loop may have ended (input done); the page still follows the robot
    if s is None:
        return None
    lat = s.latency or {}
    c = s.counters or {}
    return {
        "mode": s.mode,
        "reason": s.reason,
        "lease_holder": s.lease_holder,
        "lease_name": s.lease_name,
        "lease_epoch": s.lease_epoch,
        "latency_p50_ms": lat["p50_ns"] / 1e6 if lat.get("n") else None,
        "latency_p99_ms": lat["p99_ns"] / 1e6 if lat.get("n") else None,
        "accepted": c.get("accepted", 0),
        "rejected": rejections(c),
        "repeats": c.get("repeats", 0),
        "age_ms": (time.time_ns() - s.t_ns) / 1e6,
        "condition": condition(s),
        "loco": [round(float(x), 3) for x in s.loco],
        "rtf": s.loop.get("rtf"),
        "rtf_slow": s.loop.get("rtf") is not None and s.loop["rtf"] < RTF_WARN_BELOW,
        "realtime": realtime_note(s.loop),
    }


def _frame_stages(f: Any) -> dict:
    """The newest frame's hops (ms): encoding on the robot, the link, decoding here."""
    encoded = getattr(f.meta, "t_encoded_ns", None) or f.t_capture_ns
    return {
        "capture_to_encoded": round((encoded - f.t_capture_ns) / 1e6, 1),
        "encoded_to_received": round((f.t_received_ns - encoded) / 1e6, 1),
        "received_to_decoded": round((f.t_decoded_ns - f.t_received_ns) / 1e6, 1),
    }


def video_status(video: FrameSource | None, shown: ShownLog | None = None) -> dict:
    if video is None:
        return {"available": False, "reason": "no video receiver (homie-video not installed)"}
    f = video.latest()
    if f is None:
        return {"available": False, "reason": "no video yet", "corrupt": video.corrupt}
    age_ms = (time.time_ns() - f.t_decoded_ns) / 1e6
    live = age_ms <= NO_VIDEO_AFTER_S * 1e3
    return {
        "available": live,
        "reason": None if live else f"no frame for {age_ms / 1e3:.1f} s",
        "seq": f.seq,
        "fps": round(video.fps(), 1),
        "glass_to_decoded_ms": round((f.t_decoded_ns - f.t_capture_ns) / 1e6, 1),
        "stages_ms": _frame_stages(f),
        "width": f.width,
        "height": f.height,
        "corrupt": video.corrupt,
        "shown": shown.summary() if shown is not None else {"n": 0},
    }


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


Cameras = Callable[[str], tuple[FrameSource | None, FrameSource | None]]  # robot -> (FPV, outside view)


class WebCockpit:
    def __init__(self, cockpit: Driver, video: FrameSource | None, host: str, port: int,
                 cfg: WebConfig | None = None, outside: FrameSource | None = None,
                 cameras: Cameras | None = None) -> None:
        self.cockpit, self.video, self.host, self.port = cockpit, video, host, port
        self.cfg = cfg or WebConfig()
        self.outside = outside
        self.cameras = cameras  # opens a robot's receivers when the picker switches (None: no picker)
        self.robots: dict[str, dict] = {}  # the picker's list, refreshed by its own thread
        self._picker_stop = threading.Event()
        self.token: str | None = (None if self.cfg.token == NO_TOKEN else
                                  secrets.token_urlsafe(16) if self.cfg.token == RANDOM_TOKEN else self.cfg.token)
        self.refused_origins = 0
        self.refused_actions = 0
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._started = threading.Event()
        self._error: BaseException | None = None
        self._runner: web.AppRunner | None = None
        self.shown = ShownLog()

    def _app(self) -> web.Application:
        app = web.Application()
        app.router.add_get("/", self._index)
        app.router.add_get("/ws", self._ws)
        app.router.add_get("/static/{name}", self._static)
        app.router.add_get("/status.json", self._status_json)
        return app

    def start(self) -> None:
        """Serve in a background thread; raises (port taken, bad host) before returning."""
        self._thread = threading.Thread(target=self._serve, name="web", daemon=True)
        self._thread.start()
        self._started.wait(10)
        if self._error is not None:
            raise RuntimeError(f"cannot serve the web page on {self.host}:{self.port}: {self._error}") from self._error
        if self.cameras is not None:
            threading.Thread(target=self._discover, name="web-robots", daemon=True).start()
        log.info("operator page on %s", self.address)
        if not is_loopback(self.host):
            log.warning("the operator page on %s:%d is reachable from the network: %s", self.host, self.port,
                        "anyone who can reach it can drive the robot (--web-token none)" if self.token is None else
                        "anyone with its address can drive the robot; prefer 127.0.0.1 with an SSH tunnel, or a "
                        "reverse proxy that checks the lab's certificates (docs/operator-page.md)")
        elif self.token is None:
            log.warning("the operator page takes control actions without a token (--web-token none)")

    @property
    def address(self) -> str:
        """What the operator opens: the control token rides in the fragment, never sent to a server."""
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/" + (f"#token={self.token}" if self.token else "")

    def origin_ok(self, req: web.Request) -> bool:
        """The websocket's Origin is this page's own (or one the operator named); no Origin: not a browser."""
        origin = req.headers.get("Origin")
        if origin is None:
            return True
        bound = f"[{self.host.strip('[]')}]" if ":" in self.host else self.host
        allowed = {f"http://{h}:{self.port}" for h in ("127.0.0.1", "localhost", "[::1]", bound)}
        allowed.update(self.cfg.origin_list)
        if not is_loopback(self.host) and req.host:
            # Bound to a network address: the page may be opened under any of the machine's names.
            # The Host header is the browser's, so a rebinding page passes this; the token stops it.
            allowed.add(f"http://{req.host}")
        return origin in allowed

    def _serve(self) -> None:
        loop = asyncio.new_event_loop()
        self._loop = loop
        try:
            self._runner = web.AppRunner(self._app())
            loop.run_until_complete(self._runner.setup())
            loop.run_until_complete(web.TCPSite(self._runner, self.host, self.port).start())
        except BaseException as exc:  # noqa: BLE001 - reported to start()
            self._error = exc
            self._started.set()
            return
        self._started.set()
        loop.run_forever()
        loop.run_until_complete(self._runner.cleanup())
        loop.close()

    def _discover(self) -> None:
        from homie_cockpit.robots_cli import discover

        while not self._picker_stop.is_set():
            try:
                self.robots = discover(self.cockpit.session, 1.0)
            except Exception as exc:  # noqa: BLE001 - a failed query leaves the last list; the page goes on
                log.debug("robot discovery failed: %s", exc)
            self._picker_stop.wait(DISCOVER_EVERY_S)

    def switch(self, robot: str) -> None:
        """The cockpit and the page's video on `robot` from now on; the lease on the old one released."""
        check_id("robot", robot)
        if self.cameras is None:
            raise ValueError("this page cannot switch robots")
        if robot == self.cockpit.cfg.robot:
            return
        self.cockpit.switch_robot(robot)
        self.reopen()

    def reopen(self) -> None:
        """The page's receivers opened again for the cockpit's robot on its session as it is now
        (after a switch, or a half-open move to a new session); the old ones closed."""
        if self.cameras is None:
            return
        old = (self.video, self.outside)
        self.video, self.outside = self.cameras(self.cockpit.cfg.robot)
        self.shown = ShownLog()
        for receiver in old:
            if receiver is not None and hasattr(receiver, "close"):
                receiver.close()

    def stop(self) -> None:
        self._picker_stop.set()
        if self._loop is not None and self._loop.is_running():
            self._loop.call_soon_threadsafe(self._loop.stop)
        if self._thread is not None:
            self._thread.join(timeout=3)

    # ---- handlers ---------------------------------------------------------------------
    async def _index(self, _req: web.Request) -> web.Response:
        return web.Response(text=_static_text("index.html"), content_type="text/html")

    async def _static(self, req: web.Request) -> web.Response:
        name = req.match_info["name"]
        types = {"js": "application/javascript", "css": "text/css"}
        ext = name.rsplit(".", 1)[-1]
        if ext not in types or "/" in name:
            raise web.HTTPNotFound()
        try:
            return web.Response(text=_static_text(name), content_type=types[ext])
        except FileNotFoundError:
            raise web.HTTPNotFound() from None

    def status(self) -> dict:
        picker = [{"robot": r, "mode": e["mode"], "lease_name": e["lease_name"], "cameras": e["cameras"]}
                  for r, e in self.robots.items()]
        return {"cockpit": self.cockpit.snapshot(), "robot": robot_status(self.cockpit),
                "robot_name": self.cockpit.cfg.robot, "robots": picker, "can_switch": self.cameras is not None,
                "video": video_status(self.video, self.shown),
                "outside": video_status(self.outside) if self.outside is not None else {"available": False},
                "page": {"token_required": self.token is not None, "refused_origins": self.refused_origins,
                         "refused_actions": self.refused_actions}}

    async def _status_json(self, _req: web.Request) -> web.Response:
        return web.json_response(self.status())

    async def _ws(self, req: web.Request) -> web.StreamResponse:
        if not self.origin_ok(req):
            self.refused_origins += 1
            log.warning("refused a websocket from origin %r (not this page's)", req.headers.get("Origin"))
            raise web.HTTPForbidden(text="this websocket accepts only the operator page's own origin\n")
        ws = web.WebSocketResponse(heartbeat=5.0)
        await ws.prepare(req)
        pusher = asyncio.create_task(self._push(ws))
        authorized = [self.token is None]  # this socket showed the token (or none is needed)
        try:
            async for msg in ws:
                if msg.type == WSMsgType.TEXT:
                    await self._action(ws, msg.data, authorized)
        finally:
            pusher.cancel()
        return ws

    async def _push(self, ws: web.WebSocketResponse) -> None:
        last = {"head": None, "outside": None}
        next_status = 0.0
        while not ws.closed:
            now = time.monotonic()
            if now >= next_status:
                await ws.send_str(json.dumps({"type": "status", **self.status()}))
                next_status = now + 0.1
            for camera, source in (("head", self.video), ("outside", self.outside)):
                f = source.latest() if source is not None else None
                if f is None or f.seq == last[camera] or (time.time_ns() - f.t_decoded_ns) >= NO_VIDEO_AFTER_S * 1e9:
                    continue
                last[camera] = f.seq
                # Which frame the next binary message is, so the page can say when it showed it.
                await ws.send_str(json.dumps({"type": "frame", "seq": f.seq, "camera": camera}))
                await ws.send_bytes(f.jpeg)
                if camera == "head":
                    self.shown.pushed(f.seq, f.t_capture_ns, f.t_received_ns, time.time_ns())
            await asyncio.sleep(0.01)

    async def _reply(self, ws: web.WebSocketResponse, action, ok: bool, reason: str | None) -> None:
        await ws.send_str(json.dumps({"type": "result", "action": action, "ok": ok, "reason": reason}))

    async def _action(self, ws: web.WebSocketResponse, text: str, authorized: list[bool]) -> None:
        try:
            msg = json.loads(text)
            action = msg.get("action")
        except (json.JSONDecodeError, AttributeError):
            msg, action = {}, None
        if action == "shown":  # a report, not a control action: no reply
            self.shown.shown(msg.get("seq"), msg.get("t_shown_ms"))
            return
        if action == "auth":
            given = msg.get("token")
            ok = self.token is None or (isinstance(given, str) and hmac.compare_digest(given.encode(), self.token.encode()))
            authorized[0] = authorized[0] or ok
            await self._reply(ws, action, ok, None if ok else "wrong control token")
            return
        if action == "drive":  # the page as the input device (`--input web`): no reply unless refused
            on_drive = getattr(self.cockpit.device, "on_drive", None)
            why = "no control token" if not authorized[0] else \
                f"this cockpit's input is {self.cockpit.device.name}, not web" if on_drive is None else on_drive(msg)
            if why is not None:
                self.refused_actions += not authorized[0]
                await self._reply(ws, action, False, why)
            return
        c = self.cockpit
        calls = {
            "take": lambda: c.take_control(wait_s=2.0),
            "release": c.release_control,
            "engage": c.engage,
            "standup": c.stand_up,
            "estop": c.estop,
            "switch": lambda: self.switch(str(msg.get("robot", ""))),
        }
        if action not in calls:
            await self._reply(ws, action, False, "unknown action")
            return
        if action in CONTROL_ACTIONS and not authorized[0]:
            self.refused_actions += 1
            log.warning("web action %s refused: no control token", action)
            await self._reply(ws, action, False, "no control token: open the address the cockpit printed (…/#token=…)")
            return
        try:
            reply = await asyncio.get_running_loop().run_in_executor(None, calls[action])
            ok = reply is None or getattr(reply, "ok", True)
            reason = getattr(reply, "reason", None)
        except Exception as exc:  # a refused lease is an answer for the operator, not a crash
            ok, reason = False, str(exc)
        log.info("web action %s: %s%s", action, "ok" if ok else "refused", f" ({reason})" if reason else "")
        await self._reply(ws, action, ok, reason)


def _static_text(name: str) -> str:
    return resources.files("homie_cockpit.web").joinpath("static", name).read_text()
