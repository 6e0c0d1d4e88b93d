"""How a cockpit (and π_auto, which drives through the same `Driver`) follows the lease the
robot reports: it stops sending when someone else holds it, never takes it back from an
operator, retakes a lease that only lapsed from it, and takes up one handed to it."""

from __future__ import annotations

import threading
import time

import pytest

from homie_common.profiles import load_profile
from homie_common.session import ShutdownSignal, ZenohOptions, open_session
from homie_common.state import RobotState
from homie_drive.config import DriveConfig
from homie_drive.driver import Driver

ME = 901


@pytest.fixture
def driver(port, monkeypatch):
    session = open_session(ZenohOptions(listen=[f"tcp/127.0.0.1:{port}"]))
    d = Driver(DriveConfig(source_id=ME, auto=True, rt_priority=0), load_profile("g1"), None, session, ShutdownSignal())
    d.retakes = threading.Semaphore(0)

    def take_control(wait_s=None):  # what the robot would grant, without a robot
        d.holding = True
        d.retakes.release()
    monkeypatch.setattr(d, "take_control", take_control)
    try:
        yield d
    finally:
        d.close()
        session.close()


def state(epoch: int, holder: int | None) -> RobotState:
    return RobotState(robot="g1a", t_ns=1, mode="hold", lease_holder=holder, lease_epoch=epoch)


def holding_at(d: Driver, epoch: int) -> None:
    d.holding, d.builder.epoch, d._next_reacquire = True, epoch, 0.0


def test_an_operator_takes_over_and_releases_the_policy_stands_by(driver):
    holding_at(driver, 5)
    driver._recover_lease(state(6, 77))  # an operator acquired from the autonomous holder
    assert not driver.holding  # nothing is sent from now on
    driver._recover_lease(state(7, None))  # and released it
    driver._recover_lease(state(7, None))
    assert not driver.retakes.acquire(timeout=0.5) and not driver.holding


def test_a_lease_that_only_lapsed_from_us_is_taken_back(driver):
    holding_at(driver, 5)
    driver._recover_lease(state(6, None))  # our own lapse: one change of epoch, nobody else held it
    assert driver.retakes.acquire(timeout=5)


def test_a_lapse_after_someone_else_held_it_is_not_ours(driver):
    holding_at(driver, 5)
    driver._recover_lease(state(7, None))  # two changes: someone held it between (a missed state)
    assert not driver.retakes.acquire(timeout=0.5)


def test_a_lapse_of_a_grant_whose_answer_we_lost_is_taken_back(driver):
    holding_at(driver, 3)
    driver._recover_lease(state(4, None))  # lapsed from us: taken back ...
    assert driver.retakes.acquire(timeout=5)
    while driver._reacquiring.locked():  # the retake thread is done
        time.sleep(0.01)
    holding_at(driver, 3)  # ... but the grant's answer (epoch 5, its secret) never came
    driver._recover_lease(state(5, ME))  # the robot shows us holding a lease we cannot prove
    driver._recover_lease(state(6, None))  # our commands carry epoch 3: it lapses again
    assert driver.retakes.acquire(timeout=5)


def test_a_state_from_before_our_acquire_changes_nothing(driver):
    holding_at(driver, 5)
    driver._recover_lease(state(4, 77))  # published before the robot granted us epoch 5
    assert driver.holding and not driver.retakes.acquire(timeout=0.3)


def test_a_lease_handed_to_us_is_taken_up(driver):
    driver.holding, driver.builder.epoch = False, 5
    driver._recover_lease(state(6, ME))  # `transfer --to 901`: the robot names us the holder
    assert driver.retakes.acquire(timeout=5)


def test_epochs_wrap_at_16_bits(driver):
    holding_at(driver, 65535)
    driver._recover_lease(state(0, None))
    assert driver.retakes.acquire(timeout=5)
