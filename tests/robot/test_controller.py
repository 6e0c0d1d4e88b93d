"""The control tick on the MuJoCo G1: engage gate, velocity limit, home, damping."""

import time

import numpy as np
import pytest

from homie_common.keys import source_instance
from homie_common.lease import LeaseRequest
from homie_common.packet import ALL_VALID, CommandPacket, Flag, encode
from homie_robot.backends import BackendOptions, make_backend
from homie_robot.controller import Controller, gravity_xy
from homie_robot.intake import CommandIntake
from homie_robot.lease import LeaseArbiter
from homie_robot.supervisor import SafetyConfig

DT = 20_000_000  # one 50 Hz tick in ns; the controller's clock here is simulated time
MAX_VEL = 3.0


class Rig:
    """Controller + real MuJoCo backend + intake fed with encoded packets, on a simulated clock."""

    def __init__(self, g1, **safety):
        self.g1 = g1
        self.lease = LeaseArbiter()
        self.lease.token_appeared(source_instance(5))
        assert self.lease.handle(LeaseRequest("acquire", 5)).ok
        self.intake = CommandIntake(g1, self.lease)
        self.backend = make_backend("sim", g1, BackendOptions(harness=True))
        self.ctl = Controller(g1, self.backend, self.intake, self.lease, SafetyConfig(**safety), 50.0, MAX_VEL, 10.0)
        self.now = 0
        self.seq = 0
        self.max_arm_speed = 0.0  # the arms' joint speed at every physics step, not only at ticks
        self.max_target_step = 0.0  # the largest change of an arm's PD target from one physics step to the next
        self._watch_physics_steps()

    def _watch_physics_steps(self) -> None:
        """Look at every physics step: the arms get new targets between them (the substep hook)."""
        b, arm = self.backend, self.g1.arm_idx
        step, act = b.step, b.robot.act[arm]

        def look():
            self.max_arm_speed = max(self.max_arm_speed, float(np.abs(b.data.qvel[b.robot.vadr[arm]]).max()))
            ctrl = b.data.ctrl[act].copy()
            if self._last_ctrl is not None:
                self.max_target_step = max(self.max_target_step, float(np.abs(ctrl - self._last_ctrl).max()))
            self._last_ctrl = ctrl

        def watched(dt, between=None):
            def hook():
                look()
                new = between()
                if new is not None:  # what the backend writes before the next physics step
                    b.robot.set_ctrl(b.data, *new)
                return new
            look()  # the tick's own targets, just set
            step(dt, hook if between is not None else None)
            look()
        self._last_ctrl = None
        b.step = watched

    def send(self, arms, flags=int(ALL_VALID)):
        self.seq += 1
        p = CommandPacket(flags=flags, source_id=5, lease_epoch=self.lease.epoch, seq=self.seq,
                          loco=(0.0, 0.0, 0.0, 0.74), arms=tuple(float(a) for a in arms))
        assert self.intake.offer(encode(p, self.lease.packet_key())) is None
        self.intake.latest.mono_ns = self.now  # stamp on the simulated clock

    def tick(self, n=1, arms=None):
        for _ in range(n):
            if arms is not None:
                self.send(arms)
            self.now += DT
            self.ctl.tick(self.now)
        return self.ctl.supervisor.mode

    def arms(self):
        return self.ctl.reading.q[self.g1.arm_idx]


@pytest.fixture
def rig(g1):
    r = Rig(g1)
    r.tick(25)  # settle in the harness
    return r


def test_gate_refuses_a_pose_one_radian_away_and_nothing_moves(rig):
    start = rig.arms().copy()
    target = start.copy()
    target[3] += 1.0  # left elbow
    assert rig.tick(25, arms=target) == "engage_blocked"
    assert rig.ctl.supervisor.engage_error[3] == pytest.approx(1.0, abs=0.05)
    assert np.abs(rig.arms() - start).max() < 0.02


def test_gate_ramps_a_pose_0_3_rad_away_within_the_velocity_limit(rig):
    start = rig.arms().copy()
    target = start + 0.3 * np.sign(np.arange(14) % 2 - 0.5)
    target = np.clip(target, rig.g1.lower[rig.g1.arm_idx], rig.g1.upper[rig.g1.arm_idx])
    assert rig.tick(1, arms=target) == "engaging"
    modes = [rig.tick(1, arms=target) for _ in range(75)]
    assert "engaging" in modes and modes[-1] == "teleop"
    assert np.abs(rig.arms() - target).max() < 0.05
    assert rig.max_arm_speed < MAX_VEL, rig.max_arm_speed


def test_a_jump_while_teleop_is_velocity_limited_on_the_joints(rig):
    start = rig.arms().copy()
    rig.tick(60, arms=start)
    assert rig.ctl.supervisor.mode == "teleop"
    rig.max_arm_speed = 0.0
    jump = start.copy()
    jump[0] -= 1.5  # shoulder pitch jumps 1.5 rad in one packet
    rig.max_target_step = 0.0
    rig.tick(50, arms=jump)
    # The limit is on the PD target, at every physics step: 3 rad/s x 2 ms, never a jump.
    assert rig.max_target_step <= MAX_VEL * rig.ctl.dt_sub * (1 + 1e-6), rig.max_target_step
    # The joint following that ramp: seen at every physics step it peaks about 15 % above the
    # target's speed (the PD's lag caught up). Targets stepped once per 50 Hz tick peaked at
    # 3.60 rad/s with the same gains (20 % over), which sampling at the ticks hid (3.24).
    assert rig.max_arm_speed < MAX_VEL * 1.2, rig.max_arm_speed
    assert abs(rig.arms()[0] - jump[0]) < 0.05


def test_hold_then_home_eases_to_the_default_pose(rig):
    pose = np.array(rig.g1.arm_poses["reach"])
    rig.tick(25, arms=rig.arms())
    rig.tick(100, arms=pose)
    assert rig.ctl.supervisor.mode == "teleop"
    assert rig.tick(6) == "hold"  # commands stopped
    held = rig.arms().copy()
    assert np.abs(held - pose).max() < 0.06
    assert rig.tick(101) == "home"
    rig.tick(110)
    np.testing.assert_allclose(rig.arms(), rig.g1.default_pose[rig.g1.arm_idx], atol=0.05)


def test_damping_is_limp_not_collapse_and_needs_engage(rig):
    pose = rig.arms().copy()
    pose[[0, 7]] = -1.0  # both arms forward
    rig.tick(120, arms=pose)
    rig.send(pose, flags=int(ALL_VALID | Flag.ESTOP))
    assert rig.tick(1) == "damping"
    rig.tick(25)
    assert rig.arms()[0] > -0.95  # gravity pulls the arm down: no stiffness
    assert np.abs(rig.ctl.reading.dq).max() < 20.0  # but damped
    np.testing.assert_allclose(rig.ctl.shaper.current[rig.g1.arm_idx], rig.arms(), atol=0.05)
    assert rig.tick(10, arms=rig.arms()) == "damping"
    assert rig.ctl.supervisor.request_engage()
    assert rig.tick(1, arms=rig.arms()) == "hold"
    assert rig.tick(60, arms=rig.arms()) == "teleop"


def test_gravity_xy_of_attitudes():
    assert gravity_xy(np.array([1.0, 0, 0, 0])) == pytest.approx(0.0)
    c, s = np.cos(np.pi / 4), np.sin(np.pi / 4)  # 90 degrees about x: lying on its side
    assert gravity_xy(np.array([c, s, 0, 0])) == pytest.approx(1.0)
    a = 0.5  # pitched 0.5 rad: |g_xy| = sin(0.5)
    assert gravity_xy(np.array([np.cos(a / 2), 0, np.sin(a / 2), 0])) == pytest.approx(np.sin(a))


def test_start_damped_damps_until_engaged(g1):
    r = Rig(g1, start_damped=True)
    assert r.tick(5, arms=r.arms()) == "damping" and "--start-damped" in r.ctl.supervisor.reason
    assert not r.backend.model.actuator_gainprm[r.backend.robot.act, 0].any()  # kp 0 on every motor
    assert r.ctl.supervisor.request_engage()
    assert r.tick(1, arms=r.arms()) == "hold"
    assert r.backend.model.actuator_gainprm[r.backend.robot.act, 0].any()


def test_fall_without_harness_goes_to_damping(g1):
    r = Rig(g1)
    r.backend.harness = False
    r.backend.data.qvel[0] = 1.5  # shove the pelvis forward: with fixed legs it topples
    for _ in range(150):
        if r.tick(1) == "damping":
            break
    assert r.ctl.supervisor.mode == "damping" and "fall detected" in r.ctl.supervisor.reason


def test_silent_holder_loses_the_lease_after_one_second(rig):
    rig.tick(10, arms=rig.arms())
    epoch = rig.lease.epoch
    assert rig.lease.holder == 5
    rig.tick(49)  # 0.98 s of silence: still the holder (in hold)
    assert rig.lease.holder == 5 and rig.ctl.supervisor.mode == "hold"
    rig.tick(3)
    assert rig.lease.holder is None and rig.lease.epoch == epoch + 1 and rig.lease.counters.lapsed == 1


def test_a_packet_arriving_within_a_period_reaches_the_pd_before_the_next_tick(rig):
    """Arm targets at the physics rate: a packet accepted between two physics steps of a period
    is followed at the next step (teleop, the engaged holder's), within the slew limit."""
    start = rig.arms().copy()
    rig.tick(60, arms=start)
    assert rig.ctl.supervisor.mode == "teleop"
    goal = start.copy()
    goal[3] += 0.2  # left elbow
    sent_at = {}
    step, b = rig.backend.step, rig.backend

    def step_and_send(dt, between=None):  # the packet lands after the period's third physics step
        calls = [0]

        def hook():
            calls[0] += 1
            if calls[0] == 3:
                rig.send(goal)
                sent_at["ctrl"] = b.data.ctrl[b.robot.act[rig.g1.arm_idx]][3]
            return between()
        step(dt, hook)
    b.step = step_and_send
    applied = rig.ctl.applied_packets
    rig.ctl.tick(rig.now + DT)
    b.step = step
    assert rig.ctl.applied_packets == applied + 1  # the in-period packet, not only the tick's
    moved = b.data.ctrl[b.robot.act[rig.g1.arm_idx]][3] - sent_at["ctrl"]
    # the remaining physics steps of the period each moved the elbow target toward it, 3 rad/s at most
    assert 0 < moved <= MAX_VEL * rig.ctl.dt_sub * rig.ctl.substeps + 1e-9
    assert rig.intake.latest.t_applied_ns > 0


@pytest.mark.parametrize("catch_up_s, every_ms, reached", [(0.006, 4.0, 2), (0.0, 4.0, 1), (0.006, 2.0, 1)])
def test_two_packets_within_one_physics_step_both_reach_the_pd_in_turn(g1, catch_up_s, every_ms, reached):
    """Two packets land between the same two physics steps, the first asking the left elbow up,
    the second down. Caught up (`--arm-catch-up-ms 6`) while packets come every 4 ms into the
    PD's 2 ms, the next step moves the target up and the one after down: each packet had its
    step at the PD. Without (0), the first is overtaken and the target only goes down; so too
    when they come every 2 ms, as fast as the PD steps, where a queue would never drain."""
    rig = Rig(g1)
    rig.ctl.catch_up_ns = int(catch_up_s * 1e9)
    rig.tick(25)
    start = rig.arms().copy()
    rig.tick(60, arms=start)
    assert rig.ctl.supervisor.mode == "teleop"
    assert rig.ctl.pd_hz == 500  # this model's 2 ms, on simulated time
    now, recent = time.monotonic_ns(), list(rig.intake.recent)
    for i, cmd in enumerate(recent):  # they came at the wall-clock rate the case names
        cmd.mono_ns = now - int((len(recent) - i) * every_ms * 1e6)
    assert rig.intake.arrival_hz() == pytest.approx(1000 / every_ms)
    up, down = start.copy(), start.copy()
    up[3] += 0.3
    down[3] -= 0.3
    step, b = rig.backend.step, rig.backend
    elbow = list(rig.ctl._upper).index(rig.g1.arm_idx[3])
    targets = []  # the elbow's PD target set before each physics step of the period

    def step_and_send(dt, between=None):
        calls = [0]

        def hook():
            calls[0] += 1
            if calls[0] == 3:  # both packets land after the period's third physics step
                for arms in (up, down):
                    rig.send(arms)
                    rig.intake.latest.mono_ns = time.monotonic_ns()  # the age the catch-up judges is real
            new = between()
            targets.append(float(new[1][elbow]))
            return new
        step(dt, hook)
    b.step = step_and_send
    applied, missed = rig.ctl.applied_packets, rig.ctl.missed_packets
    rig.ctl.tick(rig.now + DT)
    b.step = step
    assert rig.ctl.applied_packets == applied + reached
    assert rig.ctl.missed_packets == missed + 2 - reached  # counted by sequence number: the overtaken one
    moves = tuple(np.sign(np.diff(targets[1:4])))  # the steps after the packets landed
    assert moves == ((1.0, -1.0) if reached == 2 else (-1.0, -1.0)), targets


def test_packets_sent_while_engaging_are_neither_replayed_nor_counted_missed(g1):
    """Three packets a tick while the engage ramp runs (it heads for the newest pose, tick by
    tick): as teleop begins, the robot follows the newest packet and counts from it, so the
    ramp's packets are not applied late in turn nor reported as missed."""
    rig = Rig(g1)
    rig.ctl.catch_up_ns = int(0.02 * 1e9)
    rig.tick(25)
    start = rig.arms().copy()
    for _ in range(200):
        if rig.ctl.supervisor.mode == "teleop":
            break
        for _ in range(3):
            rig.send(start)
        rig.tick()
    assert rig.ctl.supervisor.mode == "teleop"
    newest = rig.intake.latest
    assert rig.ctl._applied is newest and rig.ctl.applied_packets == 1
    rig.tick(10, arms=start)
    assert rig.ctl.missed_packets == 0 and rig.ctl.applied_packets == 11
