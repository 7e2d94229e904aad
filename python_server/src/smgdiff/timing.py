"""Latency figures (percentiles of a list of times) and the machine they ran on: shared by the
benchmarks, the evaluation and the replay report, so it sits below all of them."""
import os
import platform
from pathlib import Path


def percentile(sorted_values: list[float], fraction: float) -> float:
    """Nearest-rank percentile of sorted values."""
    return sorted_values[min(len(sorted_values) - 1, max(0, round(fraction * len(sorted_values)) - 1))]


def summarise(milliseconds) -> dict:
    """p50, p99 (nearest rank), max and mean of a list of times, rounded to microseconds; Nones
    for an empty list."""
    if not len(milliseconds):
        return {"p50": None, "p99": None, "max": None, "mean": None}
    ordered = sorted(float(value) for value in milliseconds)
    return {"p50": round(percentile(ordered, 0.5), 3), "p99": round(percentile(ordered, 0.99), 3),
            "max": round(ordered[-1], 3), "mean": round(sum(ordered) / len(ordered), 3)}


def machine() -> str:
    name = platform.processor() or platform.machine()
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.is_file():
        models = [line.split(":", 1)[1].strip() for line in cpuinfo.read_text().splitlines()
                  if line.startswith("model name")]
        name = models[0] if models else name
    return f"{name} ({platform.machine()}), {os.cpu_count()} CPUs, {load_average()} at start"


def load_average() -> str:
    """Other work on the machine shows in the p99 (and with several threads, in the p50 too)."""
    return f"load average {os.getloadavg()[0]:.2f}" if hasattr(os, "getloadavg") else "load average unknown"
