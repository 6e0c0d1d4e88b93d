"""What machine a benchmark ran on, written next to every figure."""

from __future__ import annotations

import os
import platform


def machine_info() -> dict:
    cpu = platform.processor() or "unknown"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "system": f"{platform.system()} {platform.release()}",
    }


def describe(info: dict) -> str:
    return f"{info['cpu']}, {info['cores']} cores, Python {info['python']}, {info['system']}"
