"""Running one seeded fault schedule end to end, in process: used by tests and benchmarks.

A schedule streams a program to a :class:`VirtualBench` with a :class:`FaultSpec`. When
the host "crashes" (:class:`HostCrashError`) or gives up (:class:`LinkError`, as a user
would see it), a new host is started from the journal, exactly as re-running
``plan-tip send`` would. The result compares the bench's pinch record with the
program's pinches one for one.
"""

from __future__ import annotations

import os
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from plancore.execution import ExecutionNoise

from ._clock import ManualClock
from ._compiler import Program, StepId
from ._errors import FirmwareRebootedError, LinkError
from ._firmware_sim import FirmwareSettings, VirtualBenchHardware, VirtualFirmware
from ._link import LinkTimeouts
from ._sender import send_program
from ._sim_transport import FaultSpec, HostCrashError, VirtualBench


@dataclass
class ScheduleResult:
    """Outcome of one schedule.

    Attributes
    ----------
    outcome : ``"completed"``, ``"reboot-stopped"`` or ``"gave-up"``
    applied : step ids of the pinches the bench applied, in order
    expected : step ids of the program's pinches, in order
    applied_twice : pinches applied more than once (sum of extra applications)
    skipped : expected pinches never applied (for a reboot stop: within the part run)
    out_of_order : the record is not a prefix-ordered copy of the expected list
    pinches_after_reboot : pinches applied after the firmware rebooted
    host_runs : hosts started (1 + restarts from the journal)
    host_writes : frames (and resync newlines) the hosts wrote
    counts : faults injected by kind
    message : the error that stopped the host, if any
    hardware : the bench (wire shape, records)
    """

    outcome: str
    applied: list[StepId]
    expected: list[StepId]
    applied_twice: int
    skipped: int
    out_of_order: bool
    pinches_after_reboot: int
    host_runs: int
    host_writes: int
    counts: Counter[str]
    message: str = ""
    hardware: VirtualBenchHardware | None = field(default=None, repr=False)


def run_schedule(program: Program, spec: FaultSpec, seed: int, journal_path: os.PathLike | str,
                 *, noise: ExecutionNoise | None = None, window: int = 4,
                 max_host_runs: int = 30) -> ScheduleResult:
    """Stream ``program`` through faults ``spec``; restart the host until done or stopped."""
    seeds = np.random.SeedSequence(seed).spawn(4)
    clock = ManualClock()
    hw = VirtualBenchHardware(program.profile, noise, np.random.default_rng(seeds[0]))
    fw = VirtualFirmware(hw, clock=clock, rng=np.random.default_rng(seeds[1]),
                         settings=FirmwareSettings(rx_frames=max(window, 1)))
    at_reboot: list[int] = []
    if spec.reboot_after_step is not None:
        fw.step_listeners.append(
            lambda o: at_reboot.append(len(hw.pinches)) if o == spec.reboot_after_step else None)
    bench = VirtualBench(fw, spec, np.random.default_rng(seeds[2]), clock)
    host_rng = np.random.default_rng(seeds[3])
    timeouts = LinkTimeouts(window=window)
    if os.path.exists(journal_path):
        os.remove(journal_path)
    outcome, message, runs = "gave-up", "", 0
    while runs < max_host_runs:
        runs += 1
        try:
            send_program(program, bench.open_port, journal_path, clock=clock,
                         timeouts=timeouts, rng=host_rng)
            outcome = "completed"
            break
        except HostCrashError:
            continue  # the host process died; a new one starts from the journal
        except FirmwareRebootedError as exc:
            outcome, message = "reboot-stopped", str(exc)
            break
        except LinkError as exc:
            message = str(exc)  # the user runs the same command again
    expected = list(program.pinch_ids)
    applied = [p.step_id for p in hw.pinches]
    seen = Counter(applied)
    twice = sum(c - 1 for c in seen.values() if c > 1)
    dedup = list(dict.fromkeys(applied))
    if outcome == "completed":
        skipped = sum(1 for sid in expected if sid not in seen)
        out_of_order = dedup != expected
    else:
        part = expected[:len(dedup)]
        skipped = sum(1 for sid in part if sid not in seen)
        out_of_order = dedup != part
    after = len(hw.pinches) - at_reboot[0] if at_reboot else 0
    return ScheduleResult(outcome=outcome, applied=applied, expected=expected,
                          applied_twice=twice, skipped=skipped, out_of_order=out_of_order,
                          pinches_after_reboot=after, host_runs=runs,
                          host_writes=bench.host_writes,
                          counts=Counter(bench.counts), message=message, hardware=hw)
