"""HIM's estimator: Sinkhorn codes, the swapped-assignment loss, and loading older states."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import pytest
import torch
from homie_train_loco.config import NetConfig
from homie_train_loco.networks import Estimator, sinkhorn

SHIPPED_RESUME = Path(__file__).resolve().parents[3] / "artifacts/loco/homie_mj_g1/resume"


def test_sinkhorn_rows_are_distributions_and_prototypes_share_the_mass():
    g = torch.Generator().manual_seed(0)
    scores = torch.nn.functional.normalize(torch.randn(512, 32, generator=g), dim=-1) @ \
        torch.nn.functional.normalize(torch.randn(64, 32, generator=g), dim=-1).T
    q = sinkhorn(scores, eps=0.05, iters=3)
    assert q.shape == (512, 64) and bool((q >= 0).all())
    assert torch.allclose(q.sum(1), torch.ones(512), atol=1e-5)
    per_proto = q.sum(0) / (512 / 64)
    assert float(per_proto.min()) > 0.5 and float(per_proto.max()) < 1.5  # near-equal use, no collapse


def test_sinkhorn_spreads_samples_that_all_prefer_one_prototype():
    scores = torch.zeros(256, 8)
    scores[:, 0] = 1.0  # every sample's favourite is prototype 0
    scores += 0.01 * torch.randn(256, 8, generator=torch.Generator().manual_seed(1))
    q = sinkhorn(scores, eps=0.05, iters=3)
    assert float(q.sum(0)[0]) < 0.3 * 256  # a plain softmax would give prototype 0 nearly all 256


def test_swap_loss_teaches_the_latent_what_the_next_frame_shows():
    """History and next frame share a hidden 4-d state; training on the swap loss alone makes the
    history's latent and the next frame's encoding pick the same prototype."""
    torch.manual_seed(0)
    cfg = NetConfig(estimator=(64,), target=(64,), latent=16, prototypes=16)
    est = Estimator(obs_size=24, frame_size=12, cfg=cfg)
    opt = torch.optim.Adam(est.parameters(), lr=3e-3)
    mix_h, mix_f = torch.randn(4, 24), torch.randn(4, 12)

    def batch(n: int = 512) -> tuple[torch.Tensor, torch.Tensor]:
        hidden = torch.randn(n, 4)
        return hidden @ mix_h + 0.05 * torch.randn(n, 24), hidden @ mix_f + 0.05 * torch.randn(n, 12)

    def agreement() -> float:
        with torch.no_grad():
            h, f = batch(2048)
            _, z = est(h)
            z_next = torch.nn.functional.normalize(est.target(f), dim=-1)
            p = est.proto.weight
            return float(((z @ p.T).argmax(1) == (z_next @ p.T).argmax(1)).float().mean())

    before = agreement()
    losses = []
    for _ in range(300):
        h, f = batch()
        _, z = est(h)
        loss = est.swap_loss(z, f, temperature=0.1, eps=0.05, iters=3)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    after = agreement()
    assert sum(losses[-20:]) / 20 < 0.8 * sum(losses[:20]) / 20
    assert after > 0.5 and after > before + 0.3, (before, after)


def old_layout_state(t) -> dict:
    """A state as the code before HIM's target network saved it: no target or prototypes, and
    one Adam over every network in the order `named_parameters` gives them."""
    state = t.state_dict()
    new = ("estimator.target.", "estimator.proto.")
    state["model"] = {k: v for k, v in state["model"].items() if not k.startswith(new)}
    params = [p for name, p in t.ac.named_parameters() if not name.startswith(new)]
    opt = torch.optim.Adam(params, lr=3e-4)
    sum(p.square().sum() for p in params).backward()
    opt.step()
    del state["est_optimizer"]
    state["optimizer"] = opt.state_dict()
    return state


def test_a_state_from_before_the_target_network_loads_and_keeps_its_learning(tmp_path):
    """Each old Adam moment lands with the optimizer that now owns its tensor; the new
    networks start fresh; training goes on."""
    from homie_train_loco.config import load_config
    from homie_train_loco.trainer import Trainer

    cfg = load_config(Path(str(resources.files("homie_train_loco").joinpath("configs/tiny.toml"))))
    cfg.run.progress = False
    source = Trainer(cfg, tmp_path / "a")
    old = old_layout_state(source)
    t = Trainer(cfg, tmp_path / "b")
    t.load_state_dict(old)
    for name, p in t.ac.named_parameters():
        if name in old["model"]:
            assert torch.equal(p.detach(), old["model"][name]), name
    old_index = {name: i for i, name in enumerate(old["model"])}  # the old single Adam's numbering
    params = dict(t.ac.named_parameters())
    for name, opt in (("actor.0.weight", t.ppo.opt), ("critic.0.bias", t.ppo.opt), ("log_std", t.ppo.opt),
                      ("estimator.net.0.weight", t.ppo.est_opt)):
        moment = opt.state[params[name]]["exp_avg"]
        assert torch.equal(moment, old["optimizer"]["state"][old_index[name]]["exp_avg"]), name
    assert params["estimator.target.0.weight"] not in t.ppo.est_opt.state  # new: no moments yet
    row = t.iterate()
    assert all(torch.isfinite(p).all() for p in t.ac.parameters()) and row["swap"] > 0
    t.env.close()
    source.env.close()


@pytest.mark.skipif(not (SHIPPED_RESUME / "envs.pt").is_file(),
                    reason=f"the shipped π_loco's resume state is not at {SHIPPED_RESUME} (a checkout without its "
                           "artifacts, e.g. a sparse one): nothing to resume")
def test_the_shipped_resume_state_resumes(tmp_path):
    from homie_train_loco.trainer import Trainer, load_state

    iteration = int(load_state(SHIPPED_RESUME)["iteration"])
    t = Trainer.resume(SHIPPED_RESUME, out_dir=tmp_path)
    t.cfg.run.progress = False
    row = t.iterate()
    assert row["iteration"] == iteration + 1
    assert all(torch.isfinite(p).all() for p in t.ac.parameters())
    t.env.close()


def test_a_resumed_run_takes_the_estimator_rate_from_its_config(tmp_path):
    """Adam's saved state carries its rate; the config's must win, or a rate could never be
    changed on resume (our G1 run needed exactly that)."""
    from homie_train_loco.config import load_config
    from homie_train_loco.trainer import Trainer

    cfg = load_config(Path(str(resources.files("homie_train_loco").joinpath("configs/tiny.toml"))))
    cfg.run.progress = False
    a = Trainer(cfg, tmp_path / "a")
    a.save(tmp_path / "state.pt")
    cfg.estimator.lr = 1e-5
    b = Trainer.resume(tmp_path / "state.pt", tmp_path / "b", cfg)
    assert [g["lr"] for g in b.ppo.est_opt.param_groups] == [1e-5]
    a.env.close()
    b.env.close()
