"""Several robot services in one process, one thread each: the robots of a shared world.

Each service keeps its own control loop, Zenoh keys, lease and supervisor, exactly as
when it runs alone; only the physics is shared. The first service to stop (shutdown, or
an error) stops the others, and closing the world releases any of them waiting for a
physics step, so the process still exits within a tick or two of SIGINT.
"""

from __future__ import annotations

import logging
import threading
from typing import Protocol

from homie_common.realtime import current_thread_id, keep_normal_priority
from homie_common.session import ShutdownSignal
from homie_robot.backends.shared_world import SharedWorld, WorldClosed

log = logging.getLogger("homie.robot")


class Runnable(Protocol):
    def run(self) -> None: ...


def run_together(services: dict[str, Runnable], world: SharedWorld, shutdown: ShutdownSignal) -> list[str]:
    """Run every service until shutdown; returns the ids of those that failed."""
    ready = threading.Barrier(len(services))
    failed: list[str] = []

    def body(robot: str, service: Runnable) -> None:
        # Every control thread is marked before any service starts promoting threads.
        keep_normal_priority(current_thread_id())
        ready.wait()
        try:
            service.run()
        except WorldClosed:
            pass
        except Exception:
            log.exception("%s: the robot service failed", robot)
            failed.append(robot)
        finally:
            shutdown.set()

    threads = [threading.Thread(target=body, args=(r, s), name=f"control-{r}") for r, s in services.items()]
    for t in threads:
        t.start()
    while any(t.is_alive() for t in threads):
        if shutdown.wait(0.1):
            world.close()  # a loop blocked in the physics barrier gets WorldClosed instead of waiting
            for t in threads:
                t.join(timeout=0.1)
    return failed
