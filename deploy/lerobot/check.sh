#!/usr/bin/env bash
# The LeRobot compatibility check, one command:
#   deploy/lerobot/check.sh [pytest args...]
# A Python 3.12 environment (LeRobot 0.6 needs it) with lerobot pinned beside homie, its
# cockpit devices and both plugins; `pip check` must be clean; then every LeRobot test:
# LeRobotDataset reads and decodes a homie recording, stock lerobot-teleoperate and
# lerobot-record drive homie-robot --sim through the plugins, and an ACT trained by stock
# lerobot-train on a homie recording drives the robot through homie-policy.
#   PY312=/path/to/python3.12  which interpreter makes the environment (default: python3.12, else pyenv's 3.12.1)
#   VENV=DIR                   where the environment lives (default .lerobot-venv; reused when it exists)
# The first run downloads LeRobot's torch (a CUDA build, about 6 GB): allow 20-30 minutes.
set -euo pipefail
cd "$(dirname "$0")/../.."
LEROBOT="lerobot[dataset,dynamixel,training]==0.6.1"
PY312=${PY312:-$(command -v python3.12 || echo "$HOME/.pyenv/versions/3.12.1/bin/python")}
VENV=${VENV:-.lerobot-venv}
if [ ! -x "$VENV/bin/python" ]; then
  "$PY312" -m venv "$VENV"
fi
"$VENV/bin/python" -m pip install --quiet -e ".[robot,cockpit,video,policy]" "$LEROBOT" pytest pytest-timeout hypothesis \
  -e plugins/lerobot_robot_homie -e plugins/lerobot_teleoperator_homie
"$VENV/bin/python" -m pip check
"$VENV/bin/python" -c 'import lerobot, homie_policy, dynamixel_sdk, torch; print("lerobot", lerobot.__version__, "| torch", torch.__version__)'
HOMIE_LEROBOT_PYTHON="$VENV/bin/python" "$VENV/bin/python" -m pytest -q -p no:cacheprovider \
  tests/policy/test_lerobot_compat.py tests/policy/test_lerobot_plugins.py tests/policy/test_lerobot_policy_e2e.py "$@"
