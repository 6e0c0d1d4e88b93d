"""Fewer triangles for the cameras: the G1's meshes decimated for rendering only.

The Menagerie G1 with its Dex3-1 hands is 629 000 triangles (the torso alone 51 000, each
finger link 30 000). On a CPU renderer (Mesa's llvmpipe, all a machine without a GPU has)
drawing them took 40-60 ms a frame whatever the image size, so the sim FPV ran at about
13 fps. A camera needs a few thousand triangles a part: each mesh is simplified here
(quadric edge collapse, `fast_simplification`) to at most `max_faces`, for the rendered
model only; physics, contacts and inertia keep the full meshes. On a few meshes the edge
collapse stops short (the pelvis at 8 906 of its 36 102 triangles, each palm near 6 000):
they are open along seams where vertices lie apart by less than a millimetre, and an edge
on a boundary does not collapse. Those are first welded (vertices within `WELD_M` merged)
and simplified again, which takes them to the target: 77 000 triangles in all became
about 57 000, and a frame costs the CPU renderer that much less.
"""

from __future__ import annotations

import hashlib
import logging
import os
from pathlib import Path

import numpy as np

from homie_sim.assets import cache_dir

log = logging.getLogger("homie.sim")
# Per mesh, for the cameras: 57 000 triangles in all, 13.5 ms of CPU a 640x480 frame on llvmpipe
# where the full 629 000 took 53 ms and the first simplified set (77 000, no welding) 20 ms.
MAX_FACES = 1200
WELD_M = 0.002  # welding grid for meshes the edge collapse leaves above 1.5 x max_faces
MESHES_ENV = "HOMIE_CAMERA_MESHES"  # "full": render the full meshes (a GPU draws them in no time)
_STL_TRIANGLE = np.dtype([("normal", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])


def read_stl(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(vertices [N, 3], faces [M, 3]) of a binary STL, shared vertices merged."""
    data = path.read_bytes()
    n = int.from_bytes(data[80:84], "little") if len(data) >= 84 else -1
    if n < 0 or len(data) != 84 + n * _STL_TRIANGLE.itemsize:
        raise ValueError(f"{path} is not a binary STL")
    tri = np.frombuffer(data, dtype=_STL_TRIANGLE, count=n, offset=84)["v"].reshape(-1, 3)
    verts, index = np.unique(tri, axis=0, return_inverse=True)
    return verts.astype(np.float64), index.reshape(-1, 3)


def weld(verts: np.ndarray, faces: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertices in one `cell`-sized grid box merged into their mean; triangles that lose a
    corner to that, and copies of a triangle, dropped."""
    _, inv = np.unique(np.round(verts / cell).astype(np.int64), axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    n = int(inv.max()) + 1
    merged = np.zeros((n, 3))
    np.add.at(merged, inv, verts)
    merged /= np.bincount(inv, minlength=n)[:, None]
    tri = inv[faces]
    tri = tri[(tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2])]
    _, first = np.unique(np.sort(tri, axis=1), axis=0, return_index=True)
    return merged, tri[np.sort(first)]


def _reduce(verts: np.ndarray, faces: np.ndarray, max_faces: int, simplify) -> tuple[np.ndarray, np.ndarray]:
    out = simplify(verts, faces, target_reduction=1.0 - max_faces / len(faces))
    if len(out[1]) > 1.5 * max_faces:  # stopped short on open seams: weld them, then again
        verts, faces = weld(verts, faces, WELD_M)
        if len(faces) > max_faces:
            out = simplify(verts, faces, target_reduction=1.0 - max_faces / len(faces))
        else:
            out = verts, faces
    return out


def _simplified(files: list[Path], max_faces: int, simplify) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """{file name: (vertices, faces)}, from the cache when it holds these files at this size."""
    h = hashlib.sha256(f"{max_faces} weld {WELD_M}\n".encode())
    for f in files:
        st = f.stat()
        h.update(f"{f.name} {st.st_size} {st.st_mtime_ns}\n".encode())
    folder = cache_dir()
    cached = folder / f"lowpoly-{h.hexdigest()[:20]}.npz" if folder is not None else None
    if cached is not None and cached.is_file():
        try:
            with np.load(cached) as z:
                return {f.name: (z[f.name + ".v"], z[f.name + ".f"]) for f in files}
        except (OSError, KeyError, ValueError):
            pass  # damaged or partial: simplify again
    out = {}
    for f in files:
        try:
            verts, faces = read_stl(f)
        except ValueError:
            continue
        if len(faces) > max_faces:
            verts, faces = _reduce(verts, faces, max_faces, simplify)
        out[f.name] = (np.asarray(verts, np.float64), np.asarray(faces, np.int64))
    if cached is not None:
        try:
            folder.mkdir(parents=True, exist_ok=True)
            tmp = cached.with_name(f"{cached.stem}.tmp{os.getpid()}.npz")
            np.savez(tmp, **{f"{k}.v": v for k, (v, _) in out.items()}, **{f"{k}.f": fc for k, (_, fc) in out.items()})
            os.replace(tmp, cached)
        except OSError as exc:
            log.info("simplified meshes not cached (%s)", exc)
    return out


def decimate(spec, mesh_dir: Path, max_faces: int = MAX_FACES) -> tuple[int, int]:
    """Replace every binary-STL mesh of `spec` (files under `mesh_dir`) by a simplified copy;
    (faces before, faces after). A mesh that cannot be read is left as it is."""
    if os.environ.get(MESHES_ENV) == "full":
        return 0, 0
    try:
        from fast_simplification import simplify
    except ImportError:
        log.info("fast_simplification is not installed: the camera renders the full meshes (slower)")
        return 0, 0
    meshes = [m for m in spec.meshes if m.file and m.file.lower().endswith(".stl") and (mesh_dir / m.file).is_file()]
    files = sorted({mesh_dir / m.file for m in meshes})
    low = _simplified(files, max_faces, simplify)
    before = after = 0
    for mesh in meshes:
        name = Path(mesh.file).name
        if name not in low:
            continue
        verts, faces = low[name]
        before += int(mesh_dir.joinpath(mesh.file).stat().st_size - 84) // _STL_TRIANGLE.itemsize
        after += len(faces)
        mesh.file = ""
        mesh.uservert = verts.ravel().tolist()
        mesh.userface = faces.ravel().tolist()
    return before, after
