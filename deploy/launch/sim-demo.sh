#!/usr/bin/env bash
# One simulated G1 driven by a scripted cockpit, no hardware: starts homie-robot --sim,
# runs homie-cockpit with a script (default: src/homie_drive/scripts/wave.txt), stops the robot.
# Usage: deploy/launch/sim-demo.sh [SCRIPT] [extra homie-cockpit args...]
set -euo pipefail
here="$(cd "$(dirname "$0")/../.." && pwd)"
script="${1:-$here/src/homie_drive/scripts/wave.txt}"
shift || true
endpoint="${HOMIE_ENDPOINT:-tcp/127.0.0.1:7447}"

homie-robot --sim --robot g1a --listen "$endpoint" &
robot=$!
trap 'kill -TERM $robot 2>/dev/null; wait $robot 2>/dev/null || true' EXIT INT TERM

homie-cockpit --robot g1a --connect "$endpoint" --input script "$script" "$@"
echo "sim-demo: script done; the robot holds its last pose (mode hold), stopping it"
