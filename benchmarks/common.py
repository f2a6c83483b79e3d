"""Shared bits of the benchmark scripts: machine description and robust statistics."""
import os
import platform
import statistics


def machine() -> str:
    model = "unknown CPU"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{model}, {os.cpu_count()} vCPUs, {platform.system()} {platform.release()}, Python {platform.python_version()}"


def summary(values) -> str:
    """Median and spread (min..max) of repeated measurements."""
    v = sorted(values)
    return f"{statistics.median(v):10.1f}  ({v[0]:.1f}..{v[-1]:.1f})"
