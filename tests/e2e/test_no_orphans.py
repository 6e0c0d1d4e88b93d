"""The harness's own test: a pytest session that fails, times out and strands a thread on purpose
must exit, and leave no process alive.

Each case runs an inner `python -m pytest` on INNER below with the reaper plugin
(`-p tests.reaper`, as tests/conftest.py loads it for the suite). The inner tests write the
pid and start time of every process they start (a real `homie-robot --sim --policy none`,
and a helper that ignores SIGTERM with a grandchild that does too) into a folder; after
the inner session this test looks them up in /proc. A control run with the reaper told to
keep its processes (HOMIE_TEST_KEEP_PROCS=1) must find them still alive: the check can see
a leak, so it fails if cleanup breaks.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from tests import reaper
from tests.timing import scaled

pytestmark = pytest.mark.e2e
ROOT = Path(__file__).resolve().parents[2]

INNER = textwrap.dedent('''
    """Inner session: each test starts processes, notes their pids, then goes wrong."""
    import os, subprocess, sys, threading, time
    from pathlib import Path

    from tests import reaper
    from tests.conftest import free_port
    from tests.e2e.procs import StateRecorder, robot

    OUT = Path(os.environ["HOMIE_INNER_OUT"])
    STUBBORN = (
        "import signal, subprocess, sys, time\\n"
        "signal.signal(signal.SIGTERM, signal.SIG_IGN)\\n"  # inherited by the grandchild
        "child = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(600)'])\\n"
        "print(child.pid, flush=True)\\n"
        "time.sleep(600)\\n"
    )

    def start_time(pid):
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[19]

    def note(name, pid):
        (OUT / f"{name}.pid").write_text(f"{pid} {start_time(pid)}")

    def test_robot_runs_then_the_test_fails(tmp_path):
        port = free_port()
        r = robot(port, tmp_path / "robot.log", "--policy", "none")
        note("robot", r.p.pid)
        rec = StateRecorder(port)
        rec.wait_ready(r)  # a real, running robot
        assert False, "failing on purpose, with the robot running"

    def test_stubborn_group_then_the_test_times_out():
        p = reaper.spawn([sys.executable, "-c", STUBBORN], stdout=subprocess.PIPE, text=True)
        note("stubborn", p.pid)
        note("grandchild", int(p.stdout.readline()))
        time.sleep(600)  # pytest-timeout fails the test

    def test_leaves_a_non_daemon_thread_running():
        threading.Thread(target=threading.Event().wait, name="stranded", daemon=False).start()
''')
INI = "[pytest]\ntimeout_method = signal\n"


def alive(pid: int, start: str) -> bool:
    """Running (not a zombie) and the same process (start time), not a reused pid."""
    try:
        head, tail = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)
    except FileNotFoundError:
        return False
    fields = tail.split()
    return fields[0] != "Z" and fields[19] == start


def in_group(pgid: int) -> list[int]:
    """Live (non-zombie) processes whose process group is `pgid`."""
    found = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except (FileNotFoundError, ProcessLookupError):
                continue
            if int(fields[2]) == pgid and fields[0] != "Z":
                found.append(int(d.name))
    return found


def run_inner(tmp_path: Path, select: str, timeout_s: float, **env: str) -> tuple[int, str, dict[str, bool]]:
    """Run the inner session; its exit status, output, and {name: still alive?} for every process
    it noted (a process, or anything in its group), looked up once the inner pytest has exited.
    Then whatever was found is killed: nothing stays behind this test either."""
    work, out = tmp_path / "inner", tmp_path / "pids"
    work.mkdir()
    out.mkdir()
    (work / "test_inner.py").write_text(INNER)
    (work / "pytest.ini").write_text(INI)
    args = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-p", "tests.reaper", "-c",
            str(work / "pytest.ini"), "--rootdir", str(work), "--timeout", "15", "-k", select, str(work / "test_inner.py")]
    inner = reaper.spawn(args, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                         env={**os.environ, "HOMIE_INNER_OUT": str(out), "PYTHONPATH": str(ROOT), **env})
    try:
        text, _ = inner.communicate(timeout=scaled(timeout_s))
    except subprocess.TimeoutExpired:
        inner.kill()
        text = inner.communicate()[0] + f"\n[the inner pytest did not exit within {scaled(timeout_s):.0f} s]"
    noted = {f.stem: f.read_text().split() for f in out.glob("*.pid")}
    up = {name: alive(int(pid), start) or bool(in_group(int(pid))) for name, (pid, start) in noted.items()}
    for name, (pid, start) in noted.items():
        if in_group(int(pid)):
            os.killpg(int(pid), signal.SIGKILL)
        if alive(int(pid), start):
            os.kill(int(pid), signal.SIGKILL)
    assert inner.returncode is not None and "did not exit within" not in text, text
    return inner.returncode, text, up


def test_failed_and_timed_out_tests_leave_no_process_behind(tmp_path):
    rc, text, up = run_inner(tmp_path, "not thread", 180)
    assert set(up) == {"robot", "stubborn", "grandchild"}, text
    assert rc == 1 and "2 failed" in text and "failing on purpose" in text and "Timeout" in text, text
    assert not any(up.values()), f"still running after the inner session: {up}\n{text}"
    assert "needed SIGKILL" in text, text  # the stubborn pair ignored SIGTERM


def test_the_check_sees_processes_that_are_left_running(tmp_path):
    """Control: the reaper told to keep them, the same check finds them alive (and kills them)."""
    rc, text, up = run_inner(tmp_path, "stubborn", 120, HOMIE_TEST_KEEP_PROCS="1")
    assert rc == 1 and "HOMIE_TEST_KEEP_PROCS set, left running" in text, text
    assert up == {"stubborn": True, "grandchild": True}, (up, text)


def test_a_stranded_thread_cannot_keep_pytest_from_exiting(tmp_path):
    """The test passes, but its non-daemon thread would block interpreter exit forever."""
    rc, text, _ = run_inner(tmp_path, "thread", 120, HOMIE_TEST_EXIT_GRACE_S="3")
    assert "1 passed" in text and "non-daemon threads still running: stranded" in text, text
    assert rc == 1 and "Timeout" in text, text  # the exit watchdog's stack dump, then _exit(1)


def test_tests_start_processes_only_through_the_reaper():
    """A Popen the reaper does not know about is what stayed behind before: none in tests/."""
    import ast

    untracked = []
    for path in sorted((ROOT / "tests").rglob("*.py")):
        if path.name == "reaper.py":
            continue
        tree = ast.parse(path.read_text(), str(path))
        tracked = {id(n.args[0]) for n in ast.walk(tree) if isinstance(n, ast.Call) and n.args
                   and isinstance(n.func, ast.Attribute) and n.func.attr == "track"}
        for n in ast.walk(tree):
            if not isinstance(n, ast.Call):
                continue
            name = n.func.attr if isinstance(n.func, ast.Attribute) else getattr(n.func, "id", "")
            if name == "Popen" or (name == "run_in" and id(n) not in tracked):
                untracked.append(f"{path.relative_to(ROOT)}:{n.lineno}")
    assert not untracked, f"start these with reaper.spawn, or wrap them in reaper.track: {untracked}"
