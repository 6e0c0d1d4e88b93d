"""`homie-cockpit --web HOST:PORT`: an aiohttp server in its own thread.

One websocket per page: the server pushes a JSON status ten times a second and every new
video frame as a binary message (the JPEG as received, latest only: a slow browser
skips frames, it never queues them); the page sends actions (take, release, engage,
estop) that call the `Driver`. Static files only, no JavaScript build step.
"""

from __future__ import annotations

import asyncio
import json
import logging
import threading
import time
from importlib import resources
from typing import Any, Protocol

from aiohttp import WSMsgType, web

from homie_drive.driver import Driver
from homie_cockpit.web.shown import ShownLog
from homie_common.state import rejections

log = logging.getLogger("homie.cockpit.web")
NO_VIDEO_AFTER_S = 1.0  # a frame older than this is "no video", never shown as if live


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


class WebCockpit:
    def __init__(self, cockpit: Driver, video: FrameSource | None, host: str, port: int) -> None:
        self.cockpit, self.video, self.host, self.port = cockpit, video, host, port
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
        log.info("operator page on http://%s:%d/", self.host, self.port)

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

    def stop(self) -> None:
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
        return {"cockpit": self.cockpit.snapshot(), "robot": robot_status(self.cockpit), "video": video_status(self.video, self.shown)}

    async def _status_json(self, _req: web.Request) -> web.Response:
        return web.json_response(self.status())

    async def _ws(self, req: web.Request) -> web.WebSocketResponse:
        ws = web.WebSocketResponse(heartbeat=5.0)
        await ws.prepare(req)
        pusher = asyncio.create_task(self._push(ws))
        try:
            async for msg in ws:
                if msg.type == WSMsgType.TEXT:
                    await self._action(ws, msg.data)
        finally:
            pusher.cancel()
        return ws

    async def _push(self, ws: web.WebSocketResponse) -> None:
        last_seq, next_status = None, 0.0
        while not ws.closed:
            now = time.monotonic()
            if now >= next_status:
                await ws.send_str(json.dumps({"type": "status", **self.status()}))
                next_status = now + 0.1
            f = self.video.latest() if self.video is not None else None
            if f is not None and f.seq != last_seq and (time.time_ns() - f.t_decoded_ns) < NO_VIDEO_AFTER_S * 1e9:
                last_seq = f.seq
                # Which frame the next binary message is, so the page can say when it showed it.
                await ws.send_str(json.dumps({"type": "frame", "seq": f.seq}))
                await ws.send_bytes(f.jpeg)
                self.shown.pushed(f.seq, f.t_capture_ns, f.t_received_ns, time.time_ns())
            await asyncio.sleep(0.01)

    async def _action(self, ws: web.WebSocketResponse, text: str) -> None:
        try:
            msg = json.loads(text)
            action = msg.get("action")
        except (json.JSONDecodeError, AttributeError):
            msg, action = {}, None
        if action == "shown":  # a report, not a control action: no reply
            self.shown.shown(msg.get("seq"), msg.get("t_shown_ms"))
            return
        c = self.cockpit
        calls = {
            "take": lambda: c.take_control(wait_s=2.0),
            "release": c.release_control,
            "engage": c.engage,
            "estop": c.estop,
        }
        if action not in calls:
            await ws.send_str(json.dumps({"type": "result", "action": action, "ok": False, "reason": "unknown action"}))
            return
        try:
            reply = await asyncio.get_running_loop().run_in_executor(None, calls[action])
            ok = reply is None or getattr(reply, "ok", True)
            reason = getattr(reply, "reason", None)
        except Exception as exc:  # a refused lease is an answer for the operator, not a crash
            ok, reason = False, str(exc)
        log.info("web action %s: %s%s", action, "ok" if ok else "refused", f" ({reason})" if reason else "")
        await ws.send_str(json.dumps({"type": "result", "action": action, "ok": ok, "reason": reason}))


def _static_text(name: str) -> str:
    return resources.files("homie_cockpit.web").joinpath("static", name).read_text()
