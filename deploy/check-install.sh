#!/usr/bin/env bash
# Checks what an install from a wheel gives, outside the source tree (issue 18's install checks):
#  1. a wheel built from the tree, installed with [robot,cockpit] in a fresh venv, runs
#     `homie-robot --sim` and `homie-cockpit --input script wave` from another folder;
#  2. `[cockpit]` alone installs neither torch nor mujoco, and its cockpit, with every device
#     emulated on pseudo-terminals, drives the robot of venv 1 over Zenoh.
# Usage: deploy/check-install.sh [WORKDIR]   (about 5 minutes; needs the network or a pip cache)
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
work="${1:-$(mktemp -d)}"
port=7519
mkdir -p "$work/elsewhere"
python3 -m pip wheel --no-deps -q -w "$work/wheel" "$repo"
wheel="$(ls "$work"/wheel/homie-*.whl)"
python3 -m venv "$work/v-robot" && "$work/v-robot/bin/pip" install -q -c "$repo/constraints-ci.txt" "$wheel[robot,cockpit]"
python3 -m venv "$work/v-cockpit" && "$work/v-cockpit/bin/pip" install -q "$wheel[cockpit]"
if "$work/v-cockpit/bin/pip" list 2>/dev/null | grep -iE '^(torch|mujoco) '; then
  echo "FAIL: [cockpit] installed torch or mujoco"; exit 1
fi
echo "ok: [cockpit] has neither torch nor mujoco"
cd "$work/elsewhere"
"$work/v-robot/bin/homie-robot" --sim --listen "tcp/127.0.0.1:$port" > robot.log 2>&1 &
robot=$!
trap 'kill $robot 2>/dev/null || true' EXIT
"$work/v-robot/bin/homie-cockpit" --input script wave --connect "tcp/127.0.0.1:$port" --lease-wait 300 \
  --rt-priority 0 --json wave.json > wave.log 2>&1
python3 -c "import json,sys; s=json.load(open('wave.json')); print('ok: wheel cockpit sent', s['sent'], 'packets'); sys.exit(s['sent'] < 100)"
"$work/v-cockpit/bin/homie-cockpit" --emulate --connect "tcp/127.0.0.1:$port" --lease-wait 60 --rt-priority 0 \
  --json emulated.json > emulated.log 2>&1 &
cockpit=$!
sleep 20
kill -INT $cockpit; wait $cockpit || true
python3 -c "import json,sys; s=json.load(open('emulated.json')); print('ok: [cockpit]-only emulated rig sent', s['sent'], 'packets'); sys.exit(s['sent'] < 100)"
grep -c "accepted\|engaged\|lease" robot.log || true
echo "all install checks passed ($work)"
