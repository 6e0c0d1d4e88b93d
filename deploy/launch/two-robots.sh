#!/usr/bin/env bash
# Two simulated G1s (g1a, g1b) on one Zenoh network, each driven by its own scripted
# cockpit at the same time: the set-up of a robot-to-robot handover, two operators, two
# leases, no cross-talk (each robot lives under its own key prefix).
# The two robots are two simulators that do not share a world; for one shared world
# (robots that can touch, an apple to hand over) see handover.sh.
# Usage: deploy/launch/two-robots.sh [SCRIPT_A] [SCRIPT_B]
set -euo pipefail
here="$(cd "$(dirname "$0")/../.." && pwd)"
script_a="${1:-$here/src/homie_drive/scripts/wave.txt}"
script_b="${2:-$here/src/homie_drive/scripts/wave.txt}"
a="${HOMIE_ENDPOINT_A:-tcp/127.0.0.1:7447}"
b="${HOMIE_ENDPOINT_B:-tcp/127.0.0.1:7448}"

homie-robot --sim --robot g1a --listen "$a" &
robot_a=$!
homie-robot --sim --robot g1b --listen "$b" --connect "$a" &
robot_b=$!
trap 'kill -TERM $robot_a $robot_b 2>/dev/null; wait $robot_a $robot_b 2>/dev/null || true' EXIT INT TERM

homie-cockpit --robot g1a --connect "$a" --name operator-a --input script "$script_a" &
cockpit_a=$!
homie-cockpit --robot g1b --connect "$b" --name operator-b --input script "$script_b"
wait $cockpit_a
echo "two-robots: both scripts done; stopping the robots"
