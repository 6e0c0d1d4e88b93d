"""r_knee bends the knee when the robot stands too high and straightens it when too low."""

from __future__ import annotations

import numpy as np
from homie_train_loco.config import RewardConfig
from homie_train_loco.rewards import knee_term

LO, HI = np.array([-0.087267, -0.087267]), np.array([2.8798, 2.8798])
SCALE = RewardConfig().scales["knee"]


def reward(h, h_cmd, knee):
    return SCALE * knee_term(np.array([h]), np.array([h_cmd]), np.array([[knee, knee]]), LO, HI)[0]


def test_scale_is_a_penalty():
    assert SCALE < 0


def test_too_high_with_straight_knees_pays_for_bending():
    # commanded a squat (0.4 m) while standing at 0.74 with the knee near its default
    assert reward(0.74, 0.40, 0.6) > reward(0.74, 0.40, 0.3)


def test_too_low_with_deep_knees_pays_for_straightening():
    # commanded 0.74 while crouched at 0.4 with the knee deeply bent
    assert reward(0.40, 0.74, 1.6) > reward(0.40, 0.74, 2.2)


def test_no_push_at_the_commanded_height():
    assert reward(0.6, 0.6, 0.3) == 0.0 and reward(0.6, 0.6, 2.0) == 0.0


def test_push_grows_with_height_error():
    assert reward(0.74, 0.30, 0.3) < reward(0.74, 0.60, 0.3) < 0
