"""The compiled-model cache: the same model as compiling the XML, a damaged file recompiled, off when asked."""

from __future__ import annotations

import mujoco
import numpy as np

from homie_common.profiles import load_profile
from homie_sim.assets import CACHE_ENV, load_model, model_path


def test_cache_gives_the_compiled_model_and_survives_damage(tmp_path, monkeypatch):
    monkeypatch.setenv(CACHE_ENV, str(tmp_path))
    g1 = load_profile("g1")
    fresh = mujoco.MjModel.from_xml_path(str(model_path(g1)))
    first = load_model(g1)  # compiles and writes the cache
    (cached,) = tmp_path.glob("g1-*.mjb")
    second = load_model(g1)  # from the cache
    for m in (first, second):
        assert (m.nq, m.nv, m.nu, m.nbody, m.ngeom) == (fresh.nq, fresh.nv, fresh.nu, fresh.nbody, fresh.ngeom)
        np.testing.assert_array_equal(m.body_mass, fresh.body_mass)
        np.testing.assert_array_equal(m.geom_size, fresh.geom_size)
    cached.write_bytes(b"not a model")  # damaged: compiled again and rewritten
    assert load_model(g1).nq == fresh.nq and cached.stat().st_size > 1000
    assert not list(tmp_path.glob("*.tmp*"))


def test_cache_off(tmp_path, monkeypatch):
    monkeypatch.setenv(CACHE_ENV, "off")
    assert load_model(load_profile("g1")).nq > 0
