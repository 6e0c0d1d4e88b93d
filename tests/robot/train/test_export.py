"""The exported weights, run by the robot's numpy network, compute what the trainer's network does."""

from __future__ import annotations

import numpy as np
import torch

from homie_robot.loco.policies import load_policy
from homie_robot.loco.profile import load_policy_profile
from homie_train_loco import export as export_mod
from homie_train_loco.config import NetConfig
from homie_train_loco.networks import ActorCritic, DeployedPolicy


def test_exported_weights_compute_the_deployed_policy(tmp_path):
    torch.manual_seed(3)
    profile = load_policy_profile("homie_g1")
    ac = ActorCritic(profile.obs_size, profile.frame_size, 90, len(profile.actions), NetConfig(), 1.0)
    for p in ac.parameters():  # the default init is small; larger weights make a mismatch visible
        p.data.normal_(0.0, 0.2)
    path = export_mod.export(ac, profile.obs_size, "homie_g1", tmp_path / "p")
    assert path.suffix == ".npz" and path.with_suffix(".toml").is_file()
    with np.load(path, allow_pickle=False) as f:
        assert not any(k.startswith(("estimator.target", "estimator.proto", "critic")) for k in f.files)
    ours = load_policy(path, load_policy_profile(path.with_suffix(".toml")))
    ref = DeployedPolicy(ac).eval()
    obs = np.random.default_rng(0).normal(size=(32, profile.obs_size)).astype(np.float32)
    with torch.no_grad():
        want = ref(torch.from_numpy(obs)).numpy()
    got = np.stack([ours(o[None]) for o in obs])
    np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(ours.batch(obs), want, rtol=1e-4, atol=1e-4)


def test_a_trusted_torchscript_checkpoint_converts_to_the_same_weights(tmp_path):
    profile = load_policy_profile("homie_g1")
    ac = ActorCritic(profile.obs_size, profile.frame_size, 90, len(profile.actions), NetConfig(), 1.0)
    traced = torch.jit.trace(DeployedPolicy(ac).eval(), torch.zeros(1, profile.obs_size))
    traced.save(str(tmp_path / "old.pt"))
    assert export_mod.main([str(tmp_path / "old.pt"), str(tmp_path / "new.npz")]) == 0
    ours = load_policy(tmp_path / "new.npz", profile)
    obs = np.random.default_rng(1).normal(size=(1, profile.obs_size)).astype(np.float32)
    with torch.no_grad():
        np.testing.assert_allclose(ours(obs), traced(torch.from_numpy(obs)).numpy()[0], rtol=1e-4, atol=1e-4)
