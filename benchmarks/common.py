"""Shared bits of the benchmark scripts: machine description and robust statistics."""
import os
import platform
import statistics


def cpu_model() -> str:
    """The CPU's model name from /proc/cpuinfo."""
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown CPU"


def machine() -> str:
    return (f"{cpu_model()}, {os.cpu_count()} vCPUs, {platform.system()} {platform.release()}, "
            f"Python {platform.python_version()}")


def summary(values) -> str:
    """Median and spread (min..max) of repeated measurements."""
    v = sorted(values)
    return f"{statistics.median(v):10.1f}  ({v[0]:.1f}..{v[-1]:.1f})"
