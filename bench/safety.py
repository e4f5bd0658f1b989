"""Time SafetyMonitor.update: microseconds per call for 3 and 8 robots.

Run ``python bench/safety.py``. Robots cross a 200 m field on straight lines (as in the paper's
scenario), r_s = 30 m, 16,000 updates per run; a plain numpy pairwise computation is timed beside
it for scale. Each figure is the best of five runs (the machine may be busy).
"""

from __future__ import annotations

import time

import numpy as np

from harness.world.safety import SafetyMonitor

STEPS = 16_000


def trajectory(n_robots: int, seed: int) -> np.ndarray:
    """``(STEPS, n_robots, 2)`` straight-line paths between random points of a 200 m field."""
    rng = np.random.default_rng(seed)
    starts, goals = rng.uniform(0, 200, (2, n_robots, 2))
    fraction = np.linspace(0.0, 1.0, STEPS)[:, None, None]
    return starts + fraction * (goals - starts)


def time_monitor(n_robots: int) -> float:
    paths = trajectory(n_robots, seed=n_robots)
    monitor = SafetyMonitor([f"robot_{k}" for k in range(n_robots)], np.zeros(n_robots), 30.0)
    start = time.perf_counter()
    for step in range(STEPS):
        monitor.update(step * 0.0025, paths[step])
    return (time.perf_counter() - start) / STEPS * 1e6


def time_numpy(n_robots: int) -> float:
    paths = trajectory(n_robots, seed=n_robots)
    upper = np.triu_indices(n_robots, 1)
    start = time.perf_counter()
    for step in range(STEPS):
        points = paths[step]
        np.linalg.norm(points[:, None] - points[None], axis=-1)[upper].min()
    return (time.perf_counter() - start) / STEPS * 1e6


if __name__ == "__main__":
    for n_robots in (3, 8):
        monitor = min(time_monitor(n_robots) for _ in range(5))
        numpy_min = min(time_numpy(n_robots) for _ in range(5))
        print(
            f"{n_robots} robots: SafetyMonitor.update {monitor:6.1f} us/call, "
            f"numpy pairwise min {numpy_min:5.1f} us/call"
        )
