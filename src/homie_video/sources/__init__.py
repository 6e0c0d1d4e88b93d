"""Camera sources behind one seam, registered by name: the service never asks which it holds.

`--source NAME[:ARG]` picks a row of `SOURCES`; each factory imports its module only when
chosen, so the pattern source needs neither MuJoCo nor a camera. A new camera is one
module and one row.
"""

from __future__ import annotations

from collections.abc import Callable

from homie_video.sources.base import CameraSource, Frame, SourceContext, SourceError, SourceUnavailable

__all__ = ["CameraSource", "Frame", "SourceContext", "SourceError", "SourceUnavailable", "SOURCES", "make_source"]


def _pattern(arg: str | None, ctx: SourceContext) -> CameraSource:
    from homie_video.sources.pattern import PatternSource

    return PatternSource(ctx.width, ctx.height, fps=ctx.fps)


def _sim(arg: str | None, ctx: SourceContext) -> CameraSource:
    from homie_video.sources.sim import SimCameraSource

    if ctx.session is None:
        raise SourceError("the sim source needs a Zenoh session to receive the robot's sim state")
    return SimCameraSource(ctx.session, ctx.robot, ctx.width, ctx.height, view=arg or "head")


def _v4l2(arg: str | None, ctx: SourceContext) -> CameraSource:
    from homie_video.sources.v4l2 import V4l2Source

    if not arg:
        raise SourceError("--source v4l2 needs a device, e.g. v4l2:/dev/video0")
    return V4l2Source(arg, ctx.width, ctx.height, ctx.fps)


def _realsense(arg: str | None, ctx: SourceContext) -> CameraSource:
    from homie_video.sources.realsense import RealSenseSource

    return RealSenseSource(ctx.width, ctx.height, ctx.fps, serial=arg or None)


SOURCES: dict[str, Callable[[str | None, SourceContext], CameraSource]] = {
    "pattern": _pattern,
    "sim": _sim,
    "v4l2": _v4l2,
    "realsense": _realsense,
}


def split_spec(spec: str) -> tuple[str, str | None]:
    """'v4l2:/dev/video0' -> ('v4l2', '/dev/video0'); 'pattern' -> ('pattern', None)."""
    name, sep, arg = spec.partition(":")
    return name, (arg if sep else None)


def make_source(spec: str, ctx: SourceContext) -> CameraSource:
    name, arg = split_spec(spec)
    try:
        factory = SOURCES[name]
    except KeyError:
        raise SourceError(f"unknown source {name!r} (available: {', '.join(SOURCES)})") from None
    return factory(arg, ctx)
