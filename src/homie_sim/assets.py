"""Finding the robot model (the robot and the sim camera both load it), with an error that says how to install it.

`load_model` keeps the compiled model in a cache: compiling the G1 with its hands from XML
(meshes decoded, inertias computed) was most of `homie-robot --sim`'s start-up, 1.9 s on
an idle core and 5-12 s on a busy or cold machine, where MuJoCo's own binary format loads
in about 0.3 s (bench/bench_startup.py). The cache key covers everything the compile
reads: MuJoCo's version and the name, size and time of every file in the model's folder.
"""

from __future__ import annotations

import hashlib
import importlib
import logging
import os
from pathlib import Path

from homie_common.profiles import RobotProfile

log = logging.getLogger("homie.sim")
CACHE_ENV = "HOMIE_MODEL_CACHE"  # a folder, or "off"


class AssetError(RuntimeError):
    pass


def model_path(profile: RobotProfile) -> Path:
    module = profile.model_package.replace("-", "_")
    try:
        pkg = importlib.import_module(module)
    except ImportError:
        raise AssetError(
            f"the {profile.name} model needs the package {profile.model_package}; "
            f"install it with: pip install {profile.model_package}"
        ) from None
    path = Path(pkg.__file__).resolve().parent / profile.model_file
    if not path.is_file():
        raise AssetError(
            f"{profile.model_package} is installed but has no {profile.model_file}; "
            f"reinstall it with: pip install --force-reinstall {profile.model_package}"
        )
    return path


def cache_dir() -> Path | None:
    where = os.environ.get(CACHE_ENV)
    if where == "off":
        return None
    if where:
        return Path(where)
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "homie" / "models"


def _key(path: Path, mujoco_version: str) -> str:
    h = hashlib.sha256(f"{mujoco_version}\n{path}\n".encode())
    for f in sorted(p for p in path.parent.rglob("*") if p.is_file()):
        st = f.stat()
        h.update(f"{f.relative_to(path.parent)} {st.st_size} {st.st_mtime_ns}\n".encode())
    return h.hexdigest()[:20]


def load_model(profile: RobotProfile):
    """The profile's MuJoCo model, from the compile cache when it is there (written when it is not)."""
    import mujoco

    path = model_path(profile)
    folder = cache_dir()
    if folder is None:
        return mujoco.MjModel.from_xml_path(str(path))
    cached = folder / f"{profile.name}-{_key(path, mujoco.__version__)}.mjb"
    if cached.is_file():
        try:
            return mujoco.MjModel.from_binary_path(str(cached))
        except Exception as exc:  # noqa: BLE001 - a damaged cache file is recompiled, never fatal
            log.warning("model cache %s unreadable (%s): compiling", cached, exc)
    model = mujoco.MjModel.from_xml_path(str(path))
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tmp = cached.with_suffix(f".tmp{os.getpid()}")
        mujoco.mj_saveModel(model, str(tmp))
        os.replace(tmp, cached)  # whole or not at all: a concurrent reader never sees half a file
        for old in folder.glob(f"{profile.name}-*.mjb"):
            if old != cached:
                old.unlink(missing_ok=True)
    except OSError as exc:
        log.info("model cache not written (%s): the next start compiles again", exc)
    return model
