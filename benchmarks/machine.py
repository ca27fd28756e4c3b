"""The machine a benchmark ran on, printed at the top of its output."""

from __future__ import annotations

import os
import platform
from datetime import datetime, timezone


def describe() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as handle:
            for line in handle:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    import numba
    import numpy

    return (f"machine: {cpu}, {os.cpu_count()} cores, {platform.system()} "
            f"{platform.release()}, Python {platform.python_version()}, numpy "
            f"{numpy.__version__}, numba {numba.__version__}; "
            f"{datetime.now(timezone.utc):%Y-%m-%d %H:%M} UTC; load average "
            f"{os.getloadavg()[0]:.2f} (other work on the machine slows every figure)")
