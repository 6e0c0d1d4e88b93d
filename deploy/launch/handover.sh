#!/usr/bin/env bash
# Two simulated G1s in ONE MuJoCo world (scene "handover": facing each other 0.9 m apart,
# an apple on a pedestal at g1a's right hand), one robot service each in one process,
# each driven by its own scripted cockpit. Default scripts: g1a picks the apple off the
# pedestal and lets it go over g1b's open left hand, which closes around it and lifts it
# (src/homie_drive/scripts/handover_a.txt and handover_b.txt; src/homie_drive/scripts/meet.txt for both
# just reaches to the middle).
# For two live operators, run instead (one terminal each):
#   homie-robot --sim --scene handover
#   homie-video --robot g1a --source sim          (the head camera sees the shared world)
#   homie-video --robot g1b --source sim
#   homie-cockpit --robot g1a --input keyboard --web 127.0.0.1:8081   (FPV on the web page)
#   homie-cockpit --robot g1b --input keyboard --web 127.0.0.1:8082
# Usage: deploy/launch/handover.sh [SCRIPT_A] [SCRIPT_B]
set -euo pipefail
here="$(cd "$(dirname "$0")/../.." && pwd)"
script_a="${1:-$here/src/homie_drive/scripts/handover_a.txt}"
script_b="${2:-$here/src/homie_drive/scripts/handover_b.txt}"
endpoint="${HOMIE_ENDPOINT:-tcp/127.0.0.1:7447}"

homie-robot --sim --scene handover --listen "$endpoint" &
robots=$!
trap 'kill -TERM $robots 2>/dev/null; wait $robots 2>/dev/null || true' EXIT INT TERM

# Both scripts start at the same moment of the world's simulated time (8 s after the robots
# start), however long each cockpit takes to come up, and play at the simulation's pace: on a
# machine too slow for real time the hands still meet as rehearsed.
start_at=8
homie-cockpit --robot g1a --connect "$endpoint" --source-id 101 --name operator-a --clock sim --start-at "$start_at" --input script "$script_a" &
cockpit_a=$!
homie-cockpit --robot g1b --connect "$endpoint" --source-id 202 --name operator-b --clock sim --start-at "$start_at" --input script "$script_b"
wait $cockpit_a
echo "handover: both scripts done; stopping the robots"
