"""Where the tests find HOMIE's released G1 checkpoint, which this repository cannot ship.

HOMIE's `deploy.onnx` is licensed CC BY-NC-SA, so it is test data a user downloads from
HOMIE's release and names with HOMIE_DEPLOY_ONNX; the tests that score it against our
simulator are skipped, saying so, when it is not there.
"""

from __future__ import annotations

import os
from pathlib import Path

ENV = "HOMIE_DEPLOY_ONNX"
CKPT = Path(os.environ.get(ENV) or Path(__file__).resolve().parents[1] / "data" / "homie" / "deploy.onnx")
