"""The camera's simplified meshes: far fewer triangles, the same robot where it stands."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from homie_common.profiles import load_profile
from homie_sim.assets import CACHE_ENV, model_path
from homie_sim.lowpoly import MAX_FACES, decimate, read_stl, weld

pytest.importorskip("fast_simplification", reason="the camera's mesh simplification needs fast-simplification: pip install -e '.[video]'")


def test_simplified_meshes_keep_the_robot(tmp_path, monkeypatch):
    monkeypatch.setenv(CACHE_ENV, str(tmp_path))
    path = model_path(load_profile("g1"))
    full = mujoco.MjModel.from_xml_path(str(path))
    spec = mujoco.MjSpec.from_file(str(path))
    before, after = decimate(spec, path.parent / spec.meshdir, max_faces=MAX_FACES)
    low = spec.compile()
    assert before == full.nmeshface and after == low.nmeshface and low.nmeshface < full.nmeshface / 5
    # the edge collapse stops short on a few open meshes (8 906 of the pelvis' 36 102); welded
    # and simplified again they reach the target too, and none is left above 1.5 x 1200
    assert np.median(low.mesh_facenum) <= MAX_FACES and max(low.mesh_facenum) <= 1.5 * MAX_FACES and low.nmeshface < 60_000
    # Each mesh geom covers the same box in the world, within a few millimetres: the same robot
    # where it stands, fewer triangles (the mesh frames themselves differ: the compiler puts
    # each mesh in its own principal axes, which simplifying turns).
    boxes = []
    for m in (full, low):
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        out = {}
        for g in np.flatnonzero(m.geom_type == mujoco.mjtGeom.mjGEOM_MESH):
            i = m.geom_dataid[g]
            v = m.mesh_vert[m.mesh_vertadr[i]:m.mesh_vertadr[i] + m.mesh_vertnum[i]]
            w = d.geom_xpos[g] + v @ d.geom_xmat[g].reshape(3, 3).T
            out[g] = (w.min(axis=0), w.max(axis=0))
        boxes.append(out)
    err = {g: np.abs(np.concatenate(boxes[0][g]) - np.concatenate(boxes[1][g])).max() for g in boxes[0]}
    hands = [e for g, e in err.items() if "hand" in full.mesh(full.geom_dataid[g]).name]
    assert max(hands) < 0.005, max(hands)  # what the FPV looks at, within 5 mm
    assert max(err.values()) < 0.02, max(err.values())  # the torso's back, behind the camera, 15 mm
    # The second time comes from the cache, and gives the same meshes.
    (cached,) = tmp_path.glob("lowpoly-*.npz")
    again = mujoco.MjSpec.from_file(str(path))
    decimate(again, path.parent / again.meshdir, max_faces=MAX_FACES)
    assert again.compile().nmeshface == low.nmeshface and cached.is_file()


def test_weld_merges_close_vertices_and_drops_what_collapses():
    verts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0.0004, 0, 0], [1, 1, 0]], dtype=float)
    faces = np.array([[0, 1, 2], [3, 1, 2], [0, 3, 1], [1, 4, 2]])  # a copy via the near twin, a sliver
    v, f = weld(verts, faces, 0.002)
    assert len(v) == 4 and len(f) == 2  # the twin merged; its copy and the collapsed sliver gone
    assert np.isclose(v, [0.0002, 0, 0], atol=1e-12).all(axis=1).any()  # the twins' mean


def test_read_stl_rejects_what_is_not_a_binary_stl(tmp_path):
    bad = tmp_path / "x.stl"
    bad.write_bytes(b"solid ascii\nfacet normal 0 0 1\n")
    with pytest.raises(ValueError, match="not a binary STL"):
        read_stl(bad)
