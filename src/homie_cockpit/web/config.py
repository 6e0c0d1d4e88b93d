"""Typed configuration of the operator page: the one place its defaults live."""

from __future__ import annotations

from dataclasses import dataclass, field

from homie_cli.options import opt

RANDOM_TOKEN = "random"
NO_TOKEN = "none"


@dataclass
class WebConfig:
    token: str = field(default=RANDOM_TOKEN, metadata=opt(
        "control token the page needs to take/release the lease, engage and stand up (random: drawn at start, "
        "printed in the page's address; none: no token, only behind a reverse proxy that authenticates)",
        flag="--web-token", metavar="TOKEN"))
    origins: str = field(default="", metadata=opt(
        "more origins the page's websocket accepts, comma-separated (a reverse proxy's, e.g. https://cockpit.lab)",
        flag="--web-origin", metavar="URL[,URL]"))
    outside_camera: str = field(default="outside", metadata=opt(
        "camera id of a view of the robot from outside, shown beside the FPV while it publishes "
        "(homie-video --source sim:outside --camera outside)", flag="--outside-camera", metavar="ID"))

    def __post_init__(self) -> None:
        if self.token not in (NO_TOKEN, RANDOM_TOKEN) and len(self.token) < 8:
            raise ValueError("--web-token must be at least 8 characters (or 'random', or 'none')")
        for origin in self.origin_list:
            if not origin.startswith(("http://", "https://")) or origin.endswith("/"):
                raise ValueError(f"--web-origin takes origins like https://cockpit.lab:8443 (no path), got {origin!r}")

    @property
    def origin_list(self) -> list[str]:
        return [o.strip() for o in self.origins.split(",") if o.strip()]
