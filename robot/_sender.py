"""Running a compiled program on the robot: journal, resume, reconnect, reboot detection.

The rules (``docs/protocol.md``, "Jobs and resume"):

1. Connect (``HELLO``). A fresh job gets a new job id; its journal header (job id,
   the firmware's boot id, plan SHA-256) is written before ``JOB`` is sent.
2. Steps are streamed in order; each confirmed step is journalled.
3. After any lost connection the host reconnects, and the firmware's ``last`` (the
   last step it executed) decides where to continue: ``last + 1``. Steps are
   idempotent by ordinal on the firmware, so a resent step is never executed twice.
4. A restarted host finds the journal and resumes the same job the same way.
5. If the firmware's boot id differs from the journal's, the firmware restarted
   mid-job: the wire's state is uncertain, so the host stops with
   :class:`FirmwareRebootedError` and asks the user, never guessing.
6. Before the first pinch of a run the user confirms (``confirm`` callback).
7. Ctrl-C sends the emergency stop line before propagating.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._clock import Clock, SystemClock
from ._compiler import Program, Step
from ._errors import (
    FirmwareError,
    FirmwareRebootedError,
    JournalError,
    LinkError,
    ProtocolError,
    SendCancelledError,
)
from ._journal import Journal
from ._link import ConnectionLostError, Hello, Link, LinkStats, LinkTimeouts, Port
from ._protocol import step_body


@dataclass
class SendReport:
    """What one :func:`send_program` call did.

    Attributes
    ----------
    job : job id on the firmware
    boot_id : the firmware's boot id
    first_ordinal : the first step this call sent (0 unless it resumed)
    resumed : True if it continued a journalled job
    completed : True if the firmware confirmed the last step
    reconnects : connections re-opened during the call
    stats : link counters summed over the sessions
    """

    job: str
    boot_id: str
    first_ordinal: int
    resumed: bool
    completed: bool = False
    reconnects: int = 0
    stats: LinkStats = field(default_factory=LinkStats)


def _hex_id(rng: np.random.Generator) -> str:
    return f"{int(rng.integers(0, 2**32)):08x}"


def describe_step(program: Program, ordinal: int) -> str:
    if ordinal < 0:
        return "before the first step"
    s = program.steps[ordinal]
    return f"step {ordinal} ({s.id}: {s.meaning})"


class _Session:
    """Connects, reconnects and checks that the firmware is the one the job started on."""

    def __init__(self, open_port: Callable[[], Port], port_name: str, clock: Clock,
                 timeouts: LinkTimeouts, rng: np.random.Generator, report_stats: LinkStats,
                 journal_path: os.PathLike | str) -> None:
        self.open_port, self.port_name = open_port, port_name
        self.clock, self.t, self.rng = clock, timeouts, rng
        self.stats = report_stats
        self.journal_path = journal_path
        self.link: Link | None = None

    def connect(self) -> tuple[Link, Hello]:
        last_exc: Exception | None = None
        for attempt in range(self.t.reconnect_attempts):
            if attempt:
                self.clock.sleep(self.t.reconnect_delay_s)
            self.drop()
            try:
                port = self.open_port()
            except LinkError as exc:
                last_exc = exc
                continue
            link = Link(port, self.clock, self.t)
            self.link = link
            try:
                return link, link.hello(_hex_id(self.rng))
            except (ConnectionLostError, FirmwareRebootedError) as exc:
                # a boot banner during the handshake: ask again; the boot id in the
                # HELLO reply is what the job layer compares
                last_exc = exc
        self.drop()
        raise LinkError(f"no answer from the robot at {self.port_name} after "
                        f"{self.t.reconnect_attempts} attempts ({last_exc}); the job is "
                        f"saved in {self.journal_path}: run the same command again to resume")

    def drop(self) -> None:
        if self.link is not None:
            self.stats.merge(self.link.stats)
            self.link.close()
            self.link = None


def _reboot_error(program: Program, journal: os.PathLike | str, old: str, new: str,
                  last: int) -> FirmwareRebootedError:
    return FirmwareRebootedError(
        f"the robot's firmware restarted during the job (boot id {old} -> {new}); the last "
        f"confirmed step was {describe_step(program, last)} (steps sent after it may or may "
        "not have run); the wire's state is uncertain, "
        "so nothing more is sent. Inspect the wire: to shape a new wire run again with "
        f"--restart (journal {journal})")


def send_program(program: Program, open_port: Callable[[], Port], journal_path: os.PathLike | str,
                 *, port_name: str = "the port", clock: Clock | None = None,
                 timeouts: LinkTimeouts | None = None,
                 confirm: Callable[[Step, bool], bool] | None = None,
                 progress: Callable[[int], None] | None = None,
                 log: Callable[[str], None] | None = None,
                 restart: bool = False,
                 rng: np.random.Generator | None = None) -> SendReport:
    """Run ``program`` on the robot behind ``open_port``, resuming a journalled job.

    Parameters
    ----------
    program : the compiled plan
    open_port : returns a newly opened port (called again on every reconnect)
    journal_path : the journal file (``Journal.path_for(plan_path)``)
    port_name : for messages
    clock, timeouts : injectable timing
    confirm : ``confirm(step, resumed) -> bool`` asked before the first pinch of this
        call; False stops with :class:`SendCancelledError`. None = no confirmation.
    progress : called with each confirmed step ordinal
    log : one-line notices (reconnects, e-stop)
    restart : ignore an unfinished journal and start a new job (a new wire is loaded)
    rng : source of the session and job ids (default: fresh OS entropy)

    Returns
    -------
    SendReport

    Raises
    ------
    FirmwareRebootedError, LinkError, FirmwareError, EmergencyStopError, JournalError,
    SendCancelledError
    """
    clock = clock or SystemClock()
    t = timeouts or LinkTimeouts()
    rng = rng if rng is not None else np.random.default_rng()
    say = log or (lambda _msg: None)
    journal = Journal(journal_path)
    state = journal.load()
    n = len(program.steps)
    if (state is not None and not state.done and not restart
            and state.plan_sha256 != program.plan.sha256):
        raise JournalError(f"journal {journal.path} holds an unfinished job of another plan "
                           f"(sha256 {state.plan_sha256[:12]}...); finish that plan or pass "
                           "--restart")
    resume = state is not None and not state.done and not restart
    stats = LinkStats()
    session = _Session(open_port, port_name, clock, t, rng, stats, journal.path)
    link, hello = session.connect()
    try:
        if resume and state is not None:
            if hello.boot_id != state.boot_id:
                raise _reboot_error(program, journal.path, state.boot_id, hello.boot_id,
                                    state.last_acked)
            job = state.job
            if hello.job == job:
                next_ord = hello.last + 1
            elif hello.job is None and state.last_acked < 0:
                link.transact([f"JOB {job} {program.plan.sha256[:12]} {n}"])
                next_ord = 0
            else:
                raise FirmwareError(f"the robot runs job {hello.job}, not this plan's job "
                                    f"{job} (journal {journal.path}); pass --restart to start "
                                    "over with a new wire")
            say(f"resuming job {job} after {describe_step(program, next_ord - 1)}")
        else:
            if hello.job is not None and hello.state == "ready" and not restart:
                raise FirmwareError(
                    f"the robot reports an unfinished job {hello.job} (last step "
                    f"{hello.last} of {hello.n_steps}); if a new wire is loaded pass --restart")
            job = _hex_id(rng)
            journal.start(plan_sha256=program.plan.sha256,
                          profile_sha256=program.profile.sha256, job=job,
                          boot_id=hello.boot_id, port=port_name, n_steps=n)
            link.transact([f"JOB {job} {program.plan.sha256[:12]} {n}"])
            next_ord = 0
        report = SendReport(job=job, boot_id=hello.boot_id, first_ordinal=next_ord,
                            resumed=resume, stats=stats)
        _stream(program, session, link, hello, report, journal, confirm, progress, say)
        journal.finish()
        report.completed = True
        return report
    except ConnectionLostError as exc:
        # lost outside the streaming loop (during JOB or SET): the job stays resumable
        raise LinkError(f"lost the robot at {port_name} ({exc}); the job is saved in "
                        f"{journal.path}: run the same command again to resume") from None
    except KeyboardInterrupt:
        if session.link is not None:
            session.link.send_estop()
        say("emergency stop sent")
        raise
    finally:
        journal.close()
        session.drop()


def _stream(program: Program, session: _Session, link: Link, hello: Hello,
            report: SendReport, journal: Journal,
            confirm: Callable[[Step, bool], bool] | None,
            progress: Callable[[int], None] | None, say: Callable[[str], None]) -> None:
    n = len(program.steps)
    settings = "SET " + " ".join(f"{k}={v}" for k, v in program.settings.items())
    next_ord = report.first_ordinal
    confirmed = confirm is None
    link.transact([settings])
    while next_ord < n:
        end = n
        if not confirmed:
            first_pinch = next((s.ordinal for s in program.steps[next_ord:] if s.is_pinch), n)
            end = first_pinch if first_pinch > next_ord else n
            if first_pinch == next_ord:
                if not confirm(program.steps[next_ord], report.resumed):
                    raise SendCancelledError(f"stopped before {describe_step(program, next_ord)} "
                                        "at the user's request; run again to resume")
                confirmed = True
        start = next_ord

        def acked(i: int, reply: Any, start: int = start) -> None:
            nonlocal next_ord
            ordinal = start + i
            if reply is not None and int(reply.fields.get("last", -1)) < ordinal:
                raise ProtocolError(f"the firmware confirmed step {ordinal} but reports "
                                    f"last={reply.fields.get('last')}")
            journal.ack(ordinal)
            next_ord = ordinal + 1
            if progress is not None:
                progress(ordinal)

        try:
            link.transact([step_body(s) for s in program.steps[start:end]], acked)
        except ConnectionLostError as exc:
            say(f"connection lost ({exc}); reconnecting")
            report.reconnects += 1
            link, new = session.connect()
            if new.boot_id != hello.boot_id:
                raise _reboot_error(program, journal.path, hello.boot_id, new.boot_id,
                                    next_ord - 1) from None
            if new.job != report.job:
                raise FirmwareError(f"after reconnecting the robot runs job {new.job}, not "
                                    f"{report.job}; stopping") from None
            if new.last < next_ord - 1:
                raise ProtocolError(f"after reconnecting the robot reports last step "
                                    f"{new.last}, but it had confirmed {next_ord - 1}") from None
            # the firmware is the authority: continue after the step it executed last
            for ordinal in range(next_ord, new.last + 1):
                journal.ack(ordinal)
                if progress is not None:
                    progress(ordinal)
            next_ord = new.last + 1
            link.transact([settings])
        except FirmwareRebootedError as exc:
            raise _reboot_error(program, journal.path, hello.boot_id, exc.boot_id,
                                next_ord - 1) from None
