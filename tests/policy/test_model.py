"""π_auto's network: the first checkpoints still load, the keypoints point where the image
is strongest, and a clocked policy refuses to run without its clock."""

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from homie_policy.auto.model import ChunkPolicy, Keypoints, PolicyConfig
from homie_policy.auto.train import load_policy

ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts" / "pi_auto"


def test_a_checkpoint_from_before_the_new_inputs_still_loads(tmp_path):
    """The first shipped checkpoints (2026-12-21) had no keypoints, clock or auxiliary head: their
    config held only these eight keys, as this file is written."""
    old = ChunkPolicy(PolicyConfig(state_dim=29, action_dim=33))
    config = {k: v for k, v in old.cfg.to_dict().items() if k not in ("keypoints", "time_input", "aux_dim")}
    assert len(config) == 8
    torch.save({"config": config, "state_names": [], "action_names": [], "fps": 10,
                "camera_key": "observation.images.head", "train": {}, "frames": 1, "episodes": 1, "step": 1,
                "state_dict": old.state_dict()}, tmp_path / "policy.pt")
    model, meta = load_policy(tmp_path)
    assert model.keypoints is None and model.clock is None
    cfg = model.cfg
    out = model.act(torch.zeros(1, cfg.height, cfg.width, 3, dtype=torch.uint8), torch.zeros(1, cfg.state_dim))
    assert out.shape == (1, cfg.chunk, cfg.action_dim) and torch.isfinite(out).all()


@pytest.mark.parametrize("task", ["pick-place", "squat-pick"])
def test_the_shipped_checkpoints_read_keypoints_and_the_clock_and_are_under_20_mb(task):
    model, meta = load_policy(ARTIFACTS / task)
    cfg = model.cfg
    assert cfg.keypoints == 32 and cfg.time_input and meta["episodes"] > 50
    out = model.act(torch.zeros(1, cfg.height, cfg.width, 3, dtype=torch.uint8), torch.zeros(1, cfg.state_dim),
                    torch.tensor([3.0]))
    assert out.shape == (1, cfg.chunk, cfg.action_dim) and torch.isfinite(out).all()
    assert (ARTIFACTS / task / "policy.pt").stat().st_size < 20e6
    assert {"successes", "episodes", "ci95"} <= set(json.loads((ARTIFACTS / task / "eval.json").read_text()))


def test_a_keypoint_is_the_expected_position_of_its_map():
    kp = Keypoints(1, 1, 4)
    with torch.no_grad():
        kp.maps.weight.fill_(1.0), kp.maps.bias.zero_()
    fine = torch.zeros(3, 1, 18, 24)
    fine[0, 0, 0, 23] = 50.0  # top right
    fine[1, 0, 17, 0] = 50.0  # bottom left
    fine[2, 0, 5, 6] = fine[2, 0, 5, 18] = 50.0  # two equal peaks: halfway between them
    xy = kp.positions(fine)[:, 0]
    assert xy[0].tolist() == pytest.approx([1.0, -1.0], abs=1e-3)
    assert xy[1].tolist() == pytest.approx([-1.0, 1.0], abs=1e-3)
    assert xy[2].tolist() == pytest.approx([(6 + 18) / 2 / 23 * 2 - 1, 5 / 17 * 2 - 1], abs=1e-3)
    assert kp(fine).shape == (3, 1, 4)


def test_a_clocked_policy_reads_the_clock_and_needs_it():
    torch.manual_seed(0)
    model = ChunkPolicy(PolicyConfig(state_dim=5, action_dim=3, keypoints=8, time_input=True)).eval()
    img, state = torch.randint(0, 255, (2, 72, 96, 3), dtype=torch.uint8), torch.zeros(2, 5)
    early, late = model.act(img, state, torch.tensor([0.0, 0.0])), model.act(img, state, torch.tensor([0.0, 15.0]))
    assert early.shape == (2, 10, 3)
    assert torch.allclose(early[0], late[0]) and not torch.allclose(early[1], late[1])
    with pytest.raises(ValueError, match="pass t"):
        model.act(img, state)


def test_the_layout_target_trains_the_image_encoder_and_leaves_the_actions_shape_alone():
    torch.manual_seed(0)
    model = ChunkPolicy(PolicyConfig(state_dim=5, action_dim=3, keypoints=4, time_input=True, aux_dim=8))
    img, state, t = torch.randint(0, 255, (2, 72, 96, 3), dtype=torch.uint8), torch.zeros(2, 5), torch.zeros(2)
    actions, where = model.forward_train(img, state, t)
    assert actions.shape == (2, 10, 3) and where.shape == (2, 8)
    assert torch.equal(model.forward_normalized(img, state, t), actions)
    where.abs().sum().backward()  # the auxiliary loss alone reaches the CNN
    assert model.image.net[0].weight.grad.abs().sum() > 0


def test_a_layout_vector_is_each_prop_where_the_seed_put_it():
    pytest.importorskip("mujoco", reason="the task scenes' layouts need MuJoCo: pip install -e '.[sim]' (the test extra has it)")
    from homie_policy.auto.data import layout_vector
    from homie_sim.tasks import PICK_PLACE, layout

    v, poses = layout_vector("pick-place", 1000), layout(PICK_PLACE, 1000)
    can, tray = poses["can"], poses["tray"]
    assert v.shape == (8,)
    assert v[:4] == pytest.approx([can.x, can.y, np.cos(4 * can.yaw), np.sin(4 * can.yaw)], abs=1e-6)
    assert v[4:] == pytest.approx([tray.x, tray.y, np.cos(4 * tray.yaw), np.sin(4 * tray.yaw)], abs=1e-6)
    turned = layout_vector("pick-place", 1001)
    assert not np.allclose(v, turned)
