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
8. A plan whose journal records a completed job is refused without ``restart``: the
   wire it shaped is already bent.
9. If the port cannot be opened when the call starts, it fails at once (no retries:
   a refused connection or a missing device does not heal in seconds) and says whether
   anything was sent; retries are for reconnecting during a job.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any

import numpy as np

from ._clock import Clock, SystemClock
from ._compiler import Program, Step
from ._errors import (
    EmergencyStopError,
    FirmwareError,
    FirmwareRebootedError,
    JournalError,
    LinkError,
    ProtocolError,
    SendCancelledError,
)
from ._journal import Journal, JournalState, local_time_text
from ._link import (
    RESTART_HINT,
    ConnectionLostError,
    Hello,
    Link,
    LinkStats,
    LinkTimeouts,
    Port,
    PortOpenError,
)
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


class _NoAnswerError(LinkError):
    """Every connection attempt failed (the caller adds what became of the job)."""


class _Session:
    """Connects, reconnects and checks that the firmware is the one the job started on."""

    def __init__(self, open_port: Callable[[], Port], port_name: str, clock: Clock,
                 timeouts: LinkTimeouts, rng: np.random.Generator,
                 report_stats: LinkStats) -> None:
        self.open_port, self.port_name = open_port, port_name
        self.clock, self.t, self.rng = clock, timeouts, rng
        self.stats = report_stats
        self.link: Link | None = None

    def connect(self, first: bool = False) -> tuple[Link, Hello]:
        """Open the port and say HELLO, retrying; ``first``: a port that cannot be opened
        fails at once (:class:`PortOpenError`)."""
        last_exc: Exception | None = None
        for attempt in range(self.t.reconnect_attempts):
            if attempt:
                self.clock.sleep(self.t.reconnect_delay_s)
            self.drop()
            try:
                port = self.open_port()
            except LinkError as exc:
                if first and isinstance(exc, PortOpenError):
                    raise
                last_exc = exc  # mid-job the port may come back (a USB re-enumeration)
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
        raise _NoAnswerError(f"no answer from the robot at {self.port_name} after "
                             f"{self.t.reconnect_attempts} attempts ({last_exc})")

    def drop(self) -> None:
        if self.link is not None:
            self.stats.merge(self.link.stats)
            self.link.close()
            self.link = None


def _saved(journal: os.PathLike | str, program: Program, last: int) -> str:
    return (f"the job is saved in {journal} ({last + 1} of {len(program.steps)} steps "
            "confirmed): run the same command again to resume")


NOTHING_SENT = "nothing was sent, so there is nothing to resume"


def _refuse_completed(state: JournalState, journal: Journal) -> None:
    when = local_time_text(state.finished_at)
    if when is None:  # a journal from before completion times were recorded
        try:
            when = local_time_text(datetime.fromtimestamp(
                journal.path.stat().st_mtime, UTC).isoformat())
        except OSError:
            when = None
    raise JournalError(f"this plan was already executed to the end on {when or 'an unknown date'}"
                       f" (job {state.job}); load a new wire and pass --restart to shape it "
                       f"again (journal {journal.path})")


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
    restart : ignore the journal (an unfinished or a completed job of this plan) and start
        a new job: a new wire is loaded
    rng : source of the session and job ids (default: fresh OS entropy)

    Returns
    -------
    SendReport

    Raises
    ------
    PortOpenError
        The port cannot be opened when the call starts (no retry); the message says
        whether a job is saved or nothing was sent.
    JournalError
        The journal holds another plan's unfinished job, or this plan's completed job
        (without ``restart``); nothing is sent.
    FirmwareRebootedError, LinkError, FirmwareError, EmergencyStopError, SendCancelledError
    """
    clock = clock or SystemClock()
    t = timeouts or LinkTimeouts()
    rng = rng if rng is not None else np.random.default_rng()
    say = log or (lambda _msg: None)
    journal = Journal(journal_path)
    state = journal.load()
    n = len(program.steps)
    same_plan = state is not None and state.plan_sha256 == program.plan.sha256
    if state is not None and not state.done and not restart and not same_plan:
        raise JournalError(f"journal {journal.path} holds an unfinished job of another plan "
                           f"(sha256 {state.plan_sha256[:12]}...); finish that plan or pass "
                           "--restart")
    if state is not None and state.done and same_plan and not restart:
        _refuse_completed(state, journal)
    resume = state is not None and not state.done and not restart
    # what became of the job if the robot cannot be reached: updated as the job advances
    last_acked = state.last_acked if resume and state is not None else -1
    job_started = resume
    stats = LinkStats()
    session = _Session(open_port, port_name, clock, t, rng, stats)

    def fate() -> str:
        return _saved(journal.path, program, last_acked) if job_started else NOTHING_SENT

    try:
        link, hello = session.connect(first=True)
    except BaseException as exc:  # nothing changed on the robot: say what became of the job
        session.drop()
        if isinstance(exc, PortOpenError):
            raise PortOpenError(exc.url, exc.reason, f"{exc.hint} {fate()}") from None
        if isinstance(exc, _NoAnswerError):
            raise LinkError(f"{exc}; {fate()}") from None
        raise
    try:
        if hello.state == "halted":
            where = (f"the job stopped after {describe_step(program, last_acked)}"
                     if job_started else "nothing was sent")
            raise EmergencyStopError(f"the robot is halted (emergency stop or a mechanical "
                                     f"fault); {where}; {RESTART_HINT}")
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
            job_started = True
            link.transact([f"JOB {job} {program.plan.sha256[:12]} {n}"])
            next_ord = 0
        report = SendReport(job=job, boot_id=hello.boot_id, first_ordinal=next_ord,
                            resumed=resume, stats=stats)

        def tracked(ordinal: int) -> None:
            nonlocal last_acked
            last_acked = max(last_acked, ordinal)
            if progress is not None:
                progress(ordinal)

        _stream(program, session, link, hello, report, journal, confirm, tracked, say)
        journal.finish()
        report.completed = True
        return report
    except _NoAnswerError as exc:  # reconnecting during the job failed
        raise LinkError(f"{exc}; {fate()}") from None
    except ConnectionLostError as exc:
        # lost outside the streaming loop (during JOB or SET): the job stays resumable
        raise LinkError(f"lost the robot at {port_name} ({exc}); {fate()}") from None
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
