"""The source registry and the command line's errors for bad choices."""

from __future__ import annotations

import pytest

from homie_video.cli import main
from homie_video.config import VideoConfig, parse_size
from homie_video.sources import SOURCES, SourceContext, SourceError, make_source, split_spec
from homie_video.sources.base import CameraSource

CTX = SourceContext(robot="g1a", camera="head", width=640, height=480, fps=30.0)


def test_registry_names_every_source():
    assert set(SOURCES) == {"pattern", "sim", "v4l2", "realsense"}


def test_make_source_gives_an_object_that_fits_the_seam():
    src = make_source("pattern", CTX)
    for attr in ("name", "continuous", "open", "read", "close"):
        assert hasattr(src, attr)
    assert isinstance(src.continuous, bool) and src.name == "pattern"
    _typed: CameraSource = src  # the Protocol is what the service holds


def test_spec_splits_at_the_first_colon():
    assert split_spec("v4l2:/dev/video0") == ("v4l2", "/dev/video0")
    assert split_spec("pattern") == ("pattern", None)
    assert split_spec("realsense:") == ("realsense", "")


def test_unknown_source_lists_the_known_ones():
    with pytest.raises(SourceError, match=r"unknown source 'webcam' \(available: pattern, sim, v4l2, realsense\)"):
        make_source("webcam", CTX)


def test_v4l2_needs_a_device_and_sim_a_session():
    with pytest.raises(SourceError, match="v4l2 needs a device"):
        make_source("v4l2", CTX)
    with pytest.raises(SourceError, match="needs a Zenoh session"):
        make_source("sim", CTX)


@pytest.mark.parametrize("text", ["640", "640x", "x480", "640*480", "axb", "10x10", "100000x480", ""])
def test_bad_size(text):
    with pytest.raises(ValueError, match="--size"):
        parse_size(text)


def test_good_size():
    assert parse_size("640x480") == (640, 480) and parse_size(" 1280X720 ") == (1280, 720)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"fps": 0}, "--fps"), ({"quality": 101}, "--quality"), ({"robot": "G1"}, "robot id"),
        ({"camera": "a/b"}, "camera id"),
    ],
)
def test_config_refuses_bad_values(kwargs, message):
    with pytest.raises(ValueError, match=message):
        VideoConfig(**kwargs)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--source", "webcam"], "unknown source 'webcam' (available: pattern, sim, v4l2, realsense)"),
        (["--size", "640"], "--size must be WIDTHxHEIGHT, e.g. 640x480, got '640'"),
        (["--quality", "0"], "--quality must be in 1..100"),
        (["--camera", "Head"], "camera id 'Head'"),
    ],
)
def test_cli_errors_exit_2_before_touching_the_network(argv, message, capsys):
    assert main([*argv, "--connect", "tcp/127.0.0.1:1"]) == 2
    assert message in capsys.readouterr().err
