"""Keyboard input: drive the loco command, arm presets and hands from a terminal.

Keys: w/s vx ±0.1 m/s, a/d yaw rate ±0.1 rad/s, r/f height ±0.02 m, space stops,
1/2/3 arm poses from the robot profile (in its order), o/c open/close both hands,
x e-stop, q quit. Arms and hands only become VALID once a key has chosen them, so
starting the keyboard never snaps the robot's arms anywhere.
"""

from __future__ import annotations

import os
import select
import sys
import termios
import threading
import tty

import numpy as np

from homie_drive.frame import InputError, TeleopFrame
from homie_common.profiles import RobotProfile

HELP = "w/s vx  a/d yaw  r/f height  space stop  1-3 arm poses  o/c hands  x e-stop  q quit"


class KeyboardInput:
    name = "keyboard"

    def __init__(self, profile: RobotProfile, fd: int | None = None) -> None:
        self.profile = profile
        self.fd = sys.stdin.fileno() if fd is None else fd
        if not os.isatty(self.fd):
            raise InputError("keyboard input needs an interactive terminal (stdin is not a TTY); use --input script FILE")
        self.loco = np.array([0.0, 0.0, 0.0, profile.loco.default_height])
        self.arms: np.ndarray | None = None
        self.hands: np.ndarray | None = None
        self.estop = False
        self.quit = False
        self._poses = list(profile.arm_poses.values())
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._saved: list | None = None
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        self._saved = termios.tcgetattr(self.fd)
        tty.setcbreak(self.fd)
        print(f"keyboard: {HELP}", file=sys.stderr)
        self._thread = threading.Thread(target=self._read_keys, name="keyboard", daemon=True)
        self._thread.start()

    def _read_keys(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self.fd], [], [], 0.1)
            if ready:
                key = os.read(self.fd, 1).decode(errors="ignore")
                with self._lock:
                    self.on_key(key)

    def on_key(self, key: str) -> None:
        lim = self.profile.loco
        steps = {"w": (0, 0.1), "s": (0, -0.1), "a": (2, 0.1), "d": (2, -0.1), "r": (3, 0.02), "f": (3, -0.02)}
        if key in steps:
            i, delta = steps[key]
            self.loco[i] += delta
            self.loco[:] = np.clip(self.loco, lim.lower(), lim.upper())
        elif key == " ":
            self.loco[:3] = 0.0
        elif key.isdigit() and 1 <= int(key) <= len(self._poses):
            self.arms = np.array(self._poses[int(key) - 1])
        elif key in ("o", "c"):
            pose = "open" if key == "o" else "closed"
            hp = self.profile.hand_poses
            self.hands = np.array(hp[f"left_{pose}"] + hp[f"right_{pose}"])
        elif key == "x":
            self.estop = True
        elif key == "q":
            self.quit = True

    def read(self, t: float) -> TeleopFrame | None:
        with self._lock:
            if self.quit:
                return None
            return TeleopFrame(
                loco=self.loco.copy(),
                arms=None if self.arms is None else self.arms.copy(),
                hands=None if self.hands is None else self.hands.copy(),
                estop=self.estop,
            )

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
        if self._saved is not None:
            termios.tcsetattr(self.fd, termios.TCSADRAIN, self._saved)
            self._saved = None
