"""Wall and CPU time of the main job's stages (for the summary and the benchmark)."""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager


class StageTimes(dict):
    """Stage name -> ``{"wall_s": float, "cpu_s": float}``, in the order they ran.

    CPU time is the process's (all threads): on a shared machine it says how much work a
    stage did when its wall time is inflated by other load. A stage timed twice adds up.
    """

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        wall, cpu = time.perf_counter(), time.process_time()
        try:
            yield
        finally:
            row = self.setdefault(name, {"wall_s": 0.0, "cpu_s": 0.0})
            row["wall_s"] += time.perf_counter() - wall
            row["cpu_s"] += time.process_time() - cpu

    def total(self) -> dict[str, float]:
        """Sum over the stages."""
        return {"wall_s": sum(r["wall_s"] for r in self.values()),
                "cpu_s": sum(r["cpu_s"] for r in self.values())}

    def line(self) -> str:
        """One summary line: total wall (CPU) and every stage's wall time."""
        tot = self.total()
        parts = ", ".join(f"{name} {r['wall_s']:.2f}" for name, r in self.items())
        return f"{tot['wall_s']:.2f} s wall ({tot['cpu_s']:.2f} s CPU): {parts} s"
