"""Write the apple handover scripts for `homie-robot --sim --scene handover`, then rehearse them.

g1a picks the apple off the pedestal with its right hand, palm down, carries it to the
middle and opens its hand over g1b's left hand, which waits below palm up and half
cupped; g1b closes around the apple and lifts it while g1a draws back. The paper's
robot-to-robot handover (Fig. 1b), with a script in place of each operator.

The key poses are said as hand poses (where the grip point goes, which way the palm
faces) and turned into joint angles by `homie_sim.reach`. Where g1b waits depends on
where the apple really hangs in g1a's hand, so g1a's script is rehearsed first and g1b's
receiving pose is solved for the apple's position at that moment. Then both scripts are
rehearsed together, with g1b's operator starting late and early as well, and the
result printed; the exit status is 1 if the apple did not end up in g1b's hand.

    python examples/make_handover.py [--out DIR]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from homie_drive.script import ScriptInput, parse_script
from homie_common.profiles import RobotProfile, load_profile
from homie_sim.reach import hand_frame, solve_arm
from homie_sim.scene import HANDOVER
from homie_robot.backends.shared_world import SharedWorld
from homie_robot.rehearse import held_by, rehearse

HERE = Path(__file__).resolve().parents[1] / "src" / "homie_drive" / "scripts"  # the shipped scripts
GIVE_AT = np.array([0.02, -0.15, 1.05])  # g1a's grip point when it holds the apple out, world (m)
RECEIVE_AT_S = 9.5  # g1b is in place under the apple by then
RELEASE_S = (10.0, 10.5)  # g1a opens its hand between these times
# g1b's grip point from the hanging apple: 9 cm toward g1b, 4 cm outward, 4 cm lower. g1a's
# opening fingers push the apple about 10 cm toward g1b as they let go; the cup waits where it
# lands. (A scan of this offset: within about 1 cm of it the apple lands in the cup, a few cm
# off it lands on the wrist and rolls off.)
RECEIVE_OFFSET = np.array([0.09, -0.04, -0.04])
CUP, HOLD = 0.5, 0.6  # g1b's hand, as a fraction of the profile's closed pose
END_S = 16.0
SETTLE_S = 2.0  # the rehearsal runs on past the scripts' end: the apple must stay put
SKEWS_S = (-1.0, 0.0, 1.0)  # g1b's script starting this much after g1a's in the rehearsal


def fmt(values: np.ndarray) -> str:
    return ",".join(f"{v:.3f}" for v in np.asarray(values, dtype=float))


def script_text(header: str, keys: list[tuple[float, str]]) -> str:
    lines = [f"# {line}" if line else "#" for line in header.strip().splitlines()]
    lines.append("# time_s  field=value ...   (format: homie_drive/script.py)")
    lines += [f"{t:.1f}  {fields}".rstrip() for t, fields in keys]
    return "\n".join(lines) + "\n"


def hand(profile: RobotProfile, side: str, fraction: float) -> str:
    return fmt(fraction * np.array(profile.hand_poses[f"{side}_closed"]))


def giver_keys(world: SharedWorld, profile: RobotProfile) -> list[tuple[float, str]]:
    """g1a: reach above the apple, down, close, lift, carry to the middle, open, draw back."""
    q0, apple = world.qpos(), world.data.body("apple").xpos.copy()
    yaw = np.radians(-30.0)  # fingers forward and a little outward: the wrist stays clear of the pedestal
    palm_down = hand_frame((np.cos(yaw), np.sin(yaw), 0.0), (0.0, 0.0, -1.0), "right")
    poses, seed = {}, None
    for name, target in (("above", apple + [0, 0, 0.10]), ("at", apple), ("lift", apple + [0, 0, 0.15]),
                         ("give", GIVE_AT), ("away", GIVE_AT + [-0.12, 0.0, 0.08])):
        sol = solve_arm(world.model, q0, "g1a/", "right", target, palm_down, q0=seed)
        if sol.position_error > (0.03 if name == "away" else 0.01):  # drawing back needs no precision
            raise SystemExit(f"g1a cannot reach {name} {target.round(3)}: {sol.position_error:.3f} m off")
        poses[name], seed = sol.q, sol.q
    rest = fmt(profile.default_pose[profile.arm_idx][7:])
    rest_left = fmt(profile.default_pose[profile.arm_idx][:7])
    return [
        (0.0, f"height=0.74 vx=0 yaw_rate=0 waist_yaw=0 left_arm={rest_left} right_arm={rest} left_hand=open right_hand=open"),
        (2.0, f"right_arm={fmt(poses['above'])}"),
        (3.5, f"right_arm={fmt(poses['at'])} right_hand=open"),
        (4.5, "right_hand=closed"),
        (6.0, f"right_arm={fmt(poses['lift'])}"),
        (8.0, f"right_arm={fmt(poses['give'])}"),
        (RELEASE_S[0], "right_hand=closed"),
        (RELEASE_S[1], f"right_arm={fmt(poses['give'])} right_hand=open"),
        (RELEASE_S[1] + 1.5, f"right_arm={fmt(poses['away'])}"),
        (END_S, ""),
    ]


def receiver_keys(world: SharedWorld, profile: RobotProfile, apple_held: np.ndarray) -> list[tuple[float, str]]:
    """g1b: left hand palm up below the middle, then under the apple, close, lift."""
    q0 = world.qpos()
    palm_up = hand_frame((-1.0, 0.0, 0.0), (0.0, 0.0, 1.0), "left")
    receive = apple_held + RECEIVE_OFFSET
    poses = {}
    # The receiving pose first; waiting below it and lifting above it are solved from it, so
    # the arm moves between them on one branch of the kinematics instead of swinging round.
    for name, target, seed in (("receive", receive, None), ("low", receive - [0, 0, 0.08], "receive"),
                               ("hold", receive + [0, 0, 0.05], "receive")):
        sol = solve_arm(world.model, q0, "g1b/", "left", target, palm_up, q0=poses.get(seed))
        if sol.position_error > 0.01:
            raise SystemExit(f"g1b cannot reach {name} {target.round(3)}: {sol.position_error:.3f} m off")
        poses[name] = sol.q
    rest = fmt(profile.default_pose[profile.arm_idx][:7])
    rest_right = fmt(profile.default_pose[profile.arm_idx][7:])
    return [
        (0.0, f"height=0.74 vx=0 yaw_rate=0 waist_yaw=0 left_arm={rest} right_arm={rest_right} left_hand=open right_hand=open"),
        (4.0, f"left_arm={fmt(poses['low'])} left_hand={hand(profile, 'left', CUP)}"),
        (7.0, f"left_arm={fmt(poses['low'])}"),
        (RECEIVE_AT_S, f"left_arm={fmt(poses['receive'])}"),
        (RELEASE_S[1] + 0.1, f"left_hand={hand(profile, 'left', CUP)}"),
        (RELEASE_S[1] + 0.9, f"left_arm={fmt(poses['receive'])} left_hand={hand(profile, 'left', HOLD)}"),
        (RELEASE_S[1] + 2.0, f"left_arm={fmt(poses['receive'])}"),
        (14.0, f"left_arm={fmt(poses['hold'])}"),
        (END_S, ""),
    ]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=HERE, help="folder for handover_a.txt and handover_b.txt")
    args = ap.parse_args(argv)
    profile = load_profile("g1")
    world = SharedWorld(profile, HANDOVER, ["g1a", "g1b"])

    a_text = script_text(GIVER_HEADER, giver_keys(world, profile))
    a = ScriptInput(parse_script(a_text, profile, "handover_a.txt"), profile)
    seen = rehearse(world, {"g1a": a}, RECEIVE_AT_S, track=("apple",))
    held = seen.position("apple", RECEIVE_AT_S)
    print(f"g1a holds the apple out at {held.round(3)} (it was lifted {held[2] - seen.position('apple', 0)[2]:+.3f} m)")

    world.reset()
    b_text = script_text(RECEIVER_HEADER, receiver_keys(world, profile, held))
    b = ScriptInput(parse_script(b_text, profile, "handover_b.txt"), profile)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "handover_a.txt").write_text(a_text)
    (args.out / "handover_b.txt").write_text(b_text)
    print(f"wrote {args.out / 'handover_a.txt'} and {args.out / 'handover_b.txt'}")

    ok = True
    for skew in SKEWS_S:
        world.reset()
        rehearse(world, {"g1a": a, "g1b": b}, END_S + SETTLE_S,
                 start_s={"g1b": max(skew, 0.0), "g1a": max(-skew, 0.0)})
        apple, touching = world.data.body("apple").xpos, sorted(world.touching("apple"))
        done = held_by(world, "apple", "g1b", "left")
        ok &= done
        print(f"g1b starting {skew:+.1f} s after g1a: apple at {apple.round(3)} touching {', '.join(touching) or 'nothing'}: "
              f"{'handed over' if done else 'NOT HANDED OVER'}")
    return 0 if ok else 1


GIVER_HEADER = """
homie cockpit script for g1a in `homie-robot --sim --scene handover` (written by
examples/make_handover.py; run it again after changing the scene):
the right hand picks the apple off the pedestal palm down, holds it out in the middle
and opens over g1b's waiting left hand at 10.0-10.5 s, then draws back.
Pair: handover_b.txt on g1b. deploy/launch/handover.sh runs both.
"""

RECEIVER_HEADER = """
homie cockpit script for g1b in `homie-robot --sim --scene handover` (written by
examples/make_handover.py): the left hand waits palm up and half cupped under
the apple g1a holds out, closes around it once g1a lets go, and lifts it.
Pair: handover_a.txt on g1a. deploy/launch/handover.sh runs both.
"""


if __name__ == "__main__":
    sys.exit(main())
