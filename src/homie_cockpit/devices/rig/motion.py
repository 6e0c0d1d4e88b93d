"""The emulators' motion script: timed key poses for arms, fingers and feet, interpolated.

Format (one key pose per line; `#` starts a comment; `loop` on a line of its own repeats
the script from 0 after its last time)::

    # time_s  field=value ...
    0    left_arm=0,0,0,0,0,0,0 right_arm=0,0,0,0,0,0,0 left_glove=0 pedals=0,0,0 buttons=0,0
    3    left_arm=-0.5,0.3,0.2,0.9,0.3,0.2,-0.2 left_glove=1
    5    pedals=0,0,0.5

Fields: `left_arm right_arm` (7 rad each, G1 order), `left_glove right_glove` (flexion
0 = open .. 1 = fist/spread: one value for all 15 channels, or 15 in frame order),
`pedals` (presses 0..1 of the yaw, height and speed pedals), `buttons` (turn, direction:
0/1, held until the next key, not interpolated). A field is interpolated linearly
between the keys that mention it and held outside them; a field never mentioned rests
(arms at 0, hands open, feet off).
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from homie_cockpit.devices.gloves.channels import N_CHANNELS

SIZES = {"left_arm": 7, "right_arm": 7, "left_glove": N_CHANNELS, "right_glove": N_CHANNELS, "pedals": 3, "buttons": 2}
STEPPED = ("buttons",)


class MotionScriptError(ValueError):
    pass


@dataclass
class _Track:
    times: list[float] = field(default_factory=list)
    values: list[np.ndarray] = field(default_factory=list)
    stepped: bool = False

    def at(self, t: float) -> np.ndarray:
        i = bisect.bisect_right(self.times, t)
        if i == 0:
            return self.values[0]
        if i == len(self.times) or self.stepped:
            return self.values[i - 1]
        t0, t1 = self.times[i - 1], self.times[i]
        w = (t - t0) / (t1 - t0)
        return (1.0 - w) * self.values[i - 1] + w * self.values[i]


@dataclass
class MotionScript:
    tracks: dict[str, _Track]
    duration: float
    loop: bool = False

    def _t(self, t: float) -> float:
        return t % self.duration if self.loop and self.duration > 0 else t

    def value(self, name: str, t: float) -> np.ndarray:
        track = self.tracks.get(name)
        return np.zeros(SIZES[name]) if track is None else track.at(self._t(t))

    def arms(self, t: float) -> list[float]:
        return [*self.value("left_arm", t), *self.value("right_arm", t)]

    def glove(self, side: str, t: float) -> np.ndarray:
        return self.value(f"{side}_glove", t)

    def pedals(self, t: float) -> np.ndarray:
        return self.value("pedals", t)

    def buttons(self, t: float) -> np.ndarray:
        return self.value("buttons", t)


def parse(text: str, source: str = "motion script") -> MotionScript:
    tracks: dict[str, _Track] = {}
    last_t, loop = 0.0, False
    for lineno, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        if line == "loop":
            loop = True
            continue
        head, *fields = line.split()
        try:
            t = float(head)
        except ValueError:
            raise MotionScriptError(f"{source}:{lineno}: a line starts with its time in seconds, got {head!r}") from None
        if t < last_t:
            raise MotionScriptError(f"{source}:{lineno}: times must not go backwards ({t} after {last_t})")
        last_t = t
        for f in fields:
            name, _, text_value = f.partition("=")
            if name not in SIZES:
                raise MotionScriptError(f"{source}:{lineno}: unknown field {name!r} (fields: {', '.join(SIZES)})")
            try:
                values = np.array([float(x) for x in text_value.split(",")])
            except ValueError:
                raise MotionScriptError(f"{source}:{lineno}: {name} needs numbers, got {text_value!r}") from None
            if values.size == 1 and name.endswith("_glove"):
                values = np.full(N_CHANNELS, values[0])
            if values.size != SIZES[name]:
                raise MotionScriptError(f"{source}:{lineno}: {name} needs {SIZES[name]} values, got {values.size}")
            track = tracks.setdefault(name, _Track(stepped=name in STEPPED))
            if track.times and track.times[-1] == t:
                track.values[-1] = values
            else:
                track.times.append(t)
                track.values.append(values)
    return MotionScript(tracks, last_t, loop)


def load(path: str | Path) -> MotionScript:
    try:
        return parse(Path(path).read_text(), str(path))
    except OSError as e:
        raise MotionScriptError(f"cannot read motion script {path}: {e}") from None


# The built-in demo: starts at the G1 zero pose (so the robot's engage gate lets it in),
# reaches, closes and opens the hands, walks a little forward, squats, turns, and loops.
DEMO = """\
0    left_arm=0,0,0,0,0,0,0 right_arm=0,0,0,0,0,0,0 left_glove=0 right_glove=0 pedals=0,0,0 buttons=0,0
2    left_arm=0,0,0,0,0,0,0 right_arm=0,0,0,0,0,0,0
4    left_arm=-0.6,0.3,0.2,0.9,0.3,0.2,-0.2 right_arm=-0.6,-0.3,-0.2,0.9,-0.3,0.2,0.2 left_glove=0 right_glove=0
5    left_glove=1 right_glove=1
6    left_glove=0 right_glove=0 pedals=0,0,0
8    pedals=0,0,0.4
10   pedals=0,0,0
11   pedals=0,0.6,0
13   pedals=0,0,0
14   pedals=0.6,0,0
16   pedals=0,0,0 left_arm=-0.6,0.3,0.2,0.9,0.3,0.2,-0.2 right_arm=-0.6,-0.3,-0.2,0.9,-0.3,0.2,0.2
18   left_arm=0,0,0,0,0,0,0 right_arm=0,0,0,0,0,0,0
20
loop
"""
