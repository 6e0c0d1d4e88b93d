"""homie-train-auto's fine-tune (`--init`): a DAgger round trains on from the checkpoint that
drove it, with that checkpoint's model and normalization, and refuses data of other joints."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from homie_policy.auto.train import TrainConfig, load_policy, train
from homie_policy.recorder.dataset import DatasetSpec, Episode, LeRobotWriter

STATE, ACTION = ["a", "b"], ["x", "y", "z"]

def dataset(root, state=STATE, episodes=3, n=20):
    spec = DatasetSpec(10, "unitree_g1", {"observation.state": state, "action": ACTION},
                       {"observation.images.head": (48, 64)})
    w = LeRobotWriter(root, spec)
    for k in range(episodes):
        t = np.linspace(0.0, 1.0, n)[:, None]
        frames = [np.full((48, 64, 3), 20 + 10 * i, np.uint8) for i in range(n)]
        w.append(Episode("pick", {"observation.state": np.hstack([t, t * (k + 1)] + [t] * (len(state) - 2)),
                                  "action": np.hstack([2 * t, -t, t * (k + 1)])}, {"observation.images.head": frames}))
    return root

def small(**kw):
    return TrainConfig(steps=60, batch=8, threads=1, image_width=32, image_height=24, keypoints=4, save_every=1000, **kw)

def test_a_fine_tune_starts_from_the_checkpoint_and_keeps_its_model_and_normalization(tmp_path):
    data = dataset(tmp_path / "demos")
    fresh = train(data, tmp_path / "fresh", small(), progress=False)
    base, _ = load_policy(tmp_path / "fresh")
    more = dataset(tmp_path / "more", episodes=4)  # other statistics than the first data
    # the model options given are the checkpoint's now: a fine-tune cannot change the image size
    tuned = train(more, tmp_path / "tuned", TrainConfig(steps=60, batch=8, threads=1, image_width=64, image_height=48,
                                                        keypoints=0, init=str(tmp_path / "fresh")), progress=False)
    model, ckpt = load_policy(tmp_path / "tuned")
    assert model.cfg == base.cfg and (model.cfg.width, model.cfg.keypoints) == (32, 4)
    for name in ("state_mean", "state_std", "action_mean", "action_std"):
        torch.testing.assert_close(getattr(model, name), getattr(base, name))
    assert ckpt["init"] == str(tmp_path / "fresh") and ckpt["episodes"] == 4
    assert tuned["first_loss"] < 0.7 * fresh["first_loss"]  # trained weights, not fresh ones
    changed = max((a - b).abs().max().item() for a, b in zip(model.state_dict().values(), base.state_dict().values()))
    assert changed > 0  # and it did train on

def test_a_fine_tune_on_other_joints_is_refused_by_name(tmp_path):
    train(dataset(tmp_path / "demos"), tmp_path / "fresh", small(), progress=False)
    other = dataset(tmp_path / "other", state=["a", "b", "c"])
    with pytest.raises(ValueError, match="state is 2 named values, the dataset's 3"):
        train(other, tmp_path / "tuned", small(init=str(tmp_path / "fresh")), progress=False)
    with pytest.raises(ValueError, match="no such file"):
        train(other, tmp_path / "tuned", small(init=str(tmp_path / "none")), progress=False)
    assert not (tmp_path / "tuned" / "policy.pt").exists()


def test_training_takes_only_the_episodes_named(tmp_path):
    from homie_policy.auto.data import load_demos

    data = dataset(tmp_path / "demos", episodes=5)
    assert np.unique(load_demos(data, (32, 24), episodes="0,3-").episode).tolist() == [0, 3, 4]
    assert np.unique(load_demos(data, (32, 24), episodes="1-2").episode).tolist() == [1, 2]
    summary = train(data, tmp_path / "some", small(episodes="2-"), progress=False)
    assert summary["episodes"] == 3
    with pytest.raises(ValueError, match="no episodes to train on among episodes 7-"):
        load_demos(data, (32, 24), episodes="7-")
    for bad in ("a-3", "3-1", "-2"):
        with pytest.raises(ValueError, match="episodes"):
            small(episodes=bad)


def test_the_cosine_rate_falls_from_the_rate_given_to_five_percent_of_it():
    from homie_policy.auto.train import learning_rate

    cfg = small(lr=1e-3, lr_schedule="cosine")
    rates = [learning_rate(cfg, k) for k in range(1, cfg.steps + 1)]
    assert rates[0] == pytest.approx(1e-3) and rates[-1] == pytest.approx(5e-5)
    assert all(a >= b for a, b in zip(rates, rates[1:]))
    assert learning_rate(small(lr=1e-3), cfg.steps) == 1e-3
    with pytest.raises(ValueError, match="lr-schedule"):
        small(lr_schedule="step")


def test_the_weight_average_follows_the_parameters_and_copies_the_buffers():
    from homie_policy.auto.train import WeightAverage

    net = torch.nn.BatchNorm1d(2)  # parameters (weight, bias) and buffers (running stats)
    avg = WeightAverage(net, decay=0.5)
    with torch.no_grad():
        net.weight.fill_(3.0)
        net.running_mean.fill_(7.0)
    avg.update(net)  # first update: memory min(0.5, 2/11)
    d = 2.0 / 11.0
    torch.testing.assert_close(avg.state["weight"], torch.full((2,), d * 1.0 + (1 - d) * 3.0))
    torch.testing.assert_close(avg.state["running_mean"], torch.full((2,), 7.0))
    assert avg.state["num_batches_tracked"] == net.num_batches_tracked


def test_a_run_with_the_average_saves_the_averaged_weights(tmp_path):
    data = dataset(tmp_path / "demos")
    train(data, tmp_path / "last", small(), progress=False)
    train(data, tmp_path / "avg", small(ema=0.9), progress=False)  # the same batches: only what is saved differs
    last, _ = load_policy(tmp_path / "last")
    avg, ckpt = load_policy(tmp_path / "avg")
    assert ckpt["train"]["ema"] == 0.9
    diffs = [(a - b).abs().max().item() for a, b in zip(avg.parameters(), last.parameters())]
    assert max(diffs) > 1e-4
    torch.testing.assert_close(avg.action_mean, last.action_mean)  # the normalization is not averaged


def copy_or_look(root, episodes=4, n=40):
    """Demonstrations where the state says the action exactly and so does the image (its brightness):
    a policy can copy its state or look; only looking survives a noisy state."""
    spec = DatasetSpec(10, "unitree_g1", {"observation.state": STATE, "action": ACTION},
                       {"observation.images.head": (48, 64)})
    w = LeRobotWriter(root, spec)
    rng = np.random.default_rng(1)
    for _ in range(episodes):
        a = rng.uniform(-1.0, 1.0, n)
        frames = [np.full((48, 64, 3), int(128 + 100 * x), np.uint8) for x in a]
        w.append(Episode("pick", {"observation.state": np.stack([a, a], 1), "action": np.stack([a, a, a], 1)},
                         {"observation.images.head": frames}))
    return root


def state_gain(path, data):
    from homie_policy.auto.data import load_demos

    model, _ = load_policy(path)
    d = load_demos(data, (model.cfg.width, model.cfg.height))
    img, st, t = torch.from_numpy(d.images), torch.from_numpy(d.state), torch.from_numpy(d.time)
    moved = st.clone()
    moved[:, 0] += 0.2
    return ((model.act(img, moved, t) - model.act(img, st, t))[:, 0, 0].mean() / 0.2).item()


def test_noise_on_the_state_it_reads_makes_the_policy_look_instead_of_copying(tmp_path):
    data = copy_or_look(tmp_path / "demos")
    for name, noise in (("copies", 0.0), ("looks", 0.5)):
        train(data, tmp_path / name, TrainConfig(steps=400, batch=16, threads=1, image_width=32, image_height=24,
                                                 keypoints=0, time_input=False, state_noise=noise), progress=False)
    assert state_gain(tmp_path / "looks", data) < 0.5 * state_gain(tmp_path / "copies", data)
    with pytest.raises(ValueError, match="--state-noise must be >= 0"):
        TrainConfig(state_noise=-0.1)
