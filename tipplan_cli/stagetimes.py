"""Wall and CPU time of the main job's stages (for the summary and the benchmark)."""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager


class StageTimes(dict):
    """Stage name -> ``{"wall_s", "cpu_s", "parallel"}``, in the order they ran.

    CPU time is the process's (all threads): on a shared machine it says how much work a
    stage did when its wall time is inflated by other load. A stage that ran in a child
    process beside the others (:mod:`tipplan_cli.background`) is ``parallel``: its CPU
    counts in the total, its wall time does not (the parent's stages cover it). A stage
    timed twice adds up.
    """

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        wall, cpu = time.perf_counter(), time.process_time()
        try:
            yield
        finally:
            self.add(name, time.perf_counter() - wall, time.process_time() - cpu)

    def add(self, name: str, wall_s: float, cpu_s: float, *, parallel: bool = False) -> None:
        """Add a stage's times (one measured elsewhere, e.g. in a child process)."""
        row = self.setdefault(name, {"wall_s": 0.0, "cpu_s": 0.0, "parallel": parallel})
        row["wall_s"] += wall_s
        row["cpu_s"] += cpu_s

    def total(self) -> dict[str, float]:
        """Wall time of the stages in sequence, CPU time of all of them."""
        return {"wall_s": sum(r["wall_s"] for r in self.values() if not r["parallel"]),
                "cpu_s": sum(r["cpu_s"] for r in self.values())}

    def line(self) -> str:
        """One summary line: total wall (CPU) and every stage's wall time."""
        tot = self.total()
        parts = ", ".join(f"{name} {r['wall_s']:.2f}" + (" (in parallel)" if r["parallel"]
                                                          else "")
                          for name, r in self.items())
        return f"{tot['wall_s']:.2f} s wall ({tot['cpu_s']:.2f} s CPU): {parts} s"
