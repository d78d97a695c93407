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
10. A job is recognised by :attr:`Program.identity` (what the robot does), not by the
    plan file's checksum: a re-planned copy of a completed plan is refused too.
11. The firmware's own interlocks back these up (docs/protocol.md): it refuses a second
    host, and a new ``JOB`` on a wire already worked on until the host sends
    ``NEWWIRE``, which it does only with ``restart`` (the user's word that a new wire
    is loaded).

The streaming core, :func:`stream_steps`, sends a run of steps over a connected
:class:`_Session` with the reconnect/resume rules above; a closed-loop sender can call
it segment by segment.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any

import numpy as np

from ._auth import AuthError, is_loopback, url_host
from ._clock import Clock, SystemClock
from ._compiler import Program, Step
from ._errors import (
    EmergencyStopError,
    FirmwareError,
    FirmwareRebootedError,
    JournalError,
    LinkError,
    ProtocolError,
    RobotBusyError,
    SendCancelledError,
    StepTimeoutError,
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
                 report_stats: LinkStats, secret: bytes | None = None,
                 require_auth: bool = False) -> None:
        self.open_port, self.port_name = open_port, port_name
        self.clock, self.t, self.rng = clock, timeouts, rng
        self.stats = report_stats
        self.secret, self.require_auth = secret, require_auth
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
            link = Link(port, self.clock, self.t, secret=self.secret,
                        require_auth=self.require_auth)
            self.link = link
            try:
                return link, link.hello(_hex_id(self.rng))
            except (ConnectionLostError, FirmwareRebootedError) as exc:
                # a boot banner during the handshake: ask again; the boot id in the
                # HELLO reply is what the job layer compares
                last_exc = exc
            except RobotBusyError as exc:
                if first:
                    raise
                last_exc = exc  # mid-job: our old connection may not be released yet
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


def is_same_plan(state: JournalState | None, program: Program) -> bool:
    """The journal's job is this program's (same job identity or same plan file)."""
    return state is not None and (state.header.get("job_identity") == program.identity
                                  or state.plan_sha256 == program.plan.sha256)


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
        f"the robot's firmware restarted during the job (boot id {old} -> {new}), so its "
        "position counters are lost; the last confirmed step was "
        f"{describe_step(program, last)} (steps sent after it may or may not have run). "
        "Nothing more is sent: this wire is half-shaped and cannot be finished. Remove it, "
        "load a new wire, and only then run the same command with --restart to shape the "
        f"new wire from the start (journal {journal})")


def _job_text(job: str | None) -> str:
    return "no job" if job is None else f"job {job}"


def _check_fresh_wire(hello: Hello, restart: bool) -> None:
    """Refuse, before a journal is written, to start a job on a wire already worked on."""
    if restart:
        return
    if hello.state == "ready":
        raise FirmwareError(
            f"the robot holds an unfinished job {hello.job} (last step {hello.last} of "
            f"{hello.n_steps}): its wire is half-shaped. Resume it from the folder of the plan "
            "that started it, or remove that wire, load a new one and pass --restart")
    if hello.state == "done" or hello.wire == "used":
        what = (f"job {hello.job} completed on it" if hello.state == "done" else
                "a job worked on it before the robot restarted")
        raise FirmwareError(f"the wire in the robot is already shaped ({what}); load a new "
                            "wire and pass --restart to shape it")


def send_program(program: Program, open_port: Callable[[], Port], journal_path: os.PathLike | str,
                 *, port_name: str = "the port", clock: Clock | None = None,
                 timeouts: LinkTimeouts | None = None,
                 confirm: Callable[[Step, bool], bool] | None = None,
                 progress: Callable[[int], None] | None = None,
                 log: Callable[[str], None] | None = None,
                 restart: bool = False,
                 rng: np.random.Generator | None = None,
                 secret: bytes | None = None,
                 pauses: Any = None) -> SendReport:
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
    secret : the shared secret (``robot.load_secret()``); required for a ``socket://``
        URL to another machine (``port_name``)
    pauses : optional closed-loop hook (``robot._closed_loop``): ``pauses.prepare(o)``
        before streaming from ordinal o (it may decide the steps from o on) returns the
        ordinal to stop after; the host streams up to it, then prepares again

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
    AuthError
        The link needs a shared secret that is missing or differs; nothing is sent.
    FirmwareRebootedError, LinkError, FirmwareError, EmergencyStopError, SendCancelledError
    """
    clock = clock or SystemClock()
    t = timeouts or LinkTimeouts()
    rng = rng if rng is not None else np.random.default_rng()
    say = log or (lambda _msg: None)
    host = url_host(port_name)
    require_auth = host is not None and not is_loopback(host)
    if require_auth and secret is None:
        raise AuthError(f"{port_name} leaves this machine, so the link needs the robot's "
                        "shared secret: put it in a file (chmod 600) and set "
                        "TIPPLAN_ROBOT_SECRET_FILE to its path (or set TIPPLAN_ROBOT_SECRET); "
                        f"{NOTHING_SENT}")
    journal = Journal(journal_path)
    state = journal.load()
    n = len(program.steps)
    identity = program.identity
    same_plan = is_same_plan(state, program)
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
    session = _Session(open_port, port_name, clock, t, rng, stats, secret, require_auth)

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
            elif hello.job is None and state.last_acked < 0 and hello.wire == "new":
                link.transact([f"JOB {job} {identity[:12]} {n}"])
                next_ord = 0
            else:
                raise FirmwareError(f"the robot has {_job_text(hello.job)}, not this plan's "
                                    f"job {job} (journal {journal.path}): another job or a new "
                                    "wire replaced it. If the wire of this job is still in the "
                                    "robot, remove it; load a new wire and pass --restart")
            say(f"resuming job {job} after {describe_step(program, next_ord - 1)}")
        else:
            _check_fresh_wire(hello, restart)
            job = _hex_id(rng)
            journal.start(plan_sha256=program.plan.sha256, job_identity=identity,
                          profile_sha256=program.profile.sha256, job=job,
                          boot_id=hello.boot_id, port=port_name, n_steps=n)
            job_started = True
            if restart:  # the user's word that a new wire is loaded: tell the firmware
                link.transact(["NEWWIRE"])
            link.transact([f"JOB {job} {identity[:12]} {n}"])
            next_ord = 0
        report = SendReport(job=job, boot_id=hello.boot_id, first_ordinal=next_ord,
                            resumed=resume, stats=stats)

        def tracked(ordinal: int) -> None:
            nonlocal last_acked
            last_acked = max(last_acked, ordinal)
            if progress is not None:
                progress(ordinal)

        if pauses is None:
            stream_steps(program, session, link, hello, report, journal, confirm, tracked, say)
        else:  # closed loop: stream to each measurement point, let the hook decide the rest
            nxt = report.first_ordinal
            while nxt < n:
                stop, first = pauses.prepare(nxt), nxt
                nxt = stream_steps(program, session, session.link or link, hello, report,
                                   journal, confirm, tracked, say, stop_after=stop, start=nxt)
                if any(program.steps[i].is_pinch for i in range(first, nxt)):
                    confirm = None  # asked once, before the job's first pinch
            pauses.prepare(n)
        journal.finish()
        report.completed = True
        return report
    except _NoAnswerError as exc:  # reconnecting during the job failed
        raise LinkError(f"{exc}; {fate()}") from None
    except StepTimeoutError as exc:
        raise StepTimeoutError(f"{exc}: check the robot (if it still moves: plan-tip send "
                               f"--estop --port {port_name}); {fate()}") from None
    except RobotBusyError as exc:
        raise RobotBusyError(f"{exc}; {fate()}") from None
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


def _confirm_keeping_session(link: Link, confirm: Callable[[Step, bool], bool], step: Step,
                             resumed: bool, interval_s: float) -> bool:
    """Ask ``confirm`` while keeping the session alive (``LAST`` every ``interval_s``), so
    that the firmware does not give an idle session to another host while a person reads
    the question. Ctrl-C arrives in this (the main) thread."""
    answer: list[bool] = []
    failure: list[BaseException] = []

    def ask() -> None:
        try:
            answer.append(bool(confirm(step, resumed)))
        except BaseException as exc:  # handed to the caller's thread below
            failure.append(exc)

    worker = threading.Thread(target=ask, name="tipplan-confirm", daemon=True)
    worker.start()
    while True:
        worker.join(interval_s)
        if not worker.is_alive():
            break
        link.keepalive()
    if failure:
        raise failure[0]
    return answer[0]


def step_deadline_s(step: Step, timeouts: LinkTimeouts) -> float:
    """The host's overall deadline for ``step``, s: its estimated duration times
    ``step_deadline_factor``, and at least ``frame_deadline_s``."""
    return max(timeouts.frame_deadline_s, timeouts.step_deadline_factor * step.duration_s)


def stream_steps(program: Program, session: _Session, link: Link, hello: Hello,
                 report: SendReport, journal: Journal,
                 confirm: Callable[[Step, bool], bool] | None,
                 progress: Callable[[int], None] | None, say: Callable[[str], None],
                 stop_after: int | None = None, start: int | None = None) -> int:
    """Stream ``program``'s steps from ``report.first_ordinal`` on the connected session.

    The reusable core of :func:`send_program`: reconnects after a lost connection and
    continues after the firmware's ``last`` (never resending an executed step), checks
    the boot id, journals every confirmed step, asks ``confirm`` before the first pinch
    and applies each step's overall deadline. ``start``: the first ordinal to send
    (default ``report.first_ordinal``); ``stop_after``: return once that ordinal is
    confirmed (a closed-loop sender streams segment by segment, then continues with
    ``start`` = the returned value on ``session.link``).

    Returns
    -------
    int, the next ordinal to send (``len(program.steps)`` when the job is complete)
    """
    n = len(program.steps) if stop_after is None else stop_after + 1
    settings = "SET " + " ".join(f"{k}={v}" for k, v in program.settings.items())
    next_ord = report.first_ordinal if start is None else start
    confirmed = confirm is None
    link.transact([settings])
    while next_ord < n:
        end = n
        if not confirmed:
            first_pinch = next((s.ordinal for s in program.steps[next_ord:] if s.is_pinch), n)
            end = first_pinch if first_pinch > next_ord else n
            if first_pinch == next_ord:
                if not _confirm_keeping_session(link, confirm, program.steps[next_ord],
                                                report.resumed, session.t.keepalive_s):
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

        run = program.steps[start:end]
        try:
            link.transact([step_body(s) for s in run], acked,
                          deadlines_s=[step_deadline_s(s, session.t) for s in run],
                          describe=lambda i, run=run: describe_step(program, run[i].ordinal))
        except ConnectionLostError as exc:
            say(f"connection lost ({exc}); reconnecting")
            report.reconnects += 1
            link, new = session.connect()
            if new.boot_id != hello.boot_id:
                raise _reboot_error(program, journal.path, hello.boot_id, new.boot_id,
                                    next_ord - 1) from None
            if new.job != report.job:
                raise FirmwareError(f"after reconnecting the robot has {_job_text(new.job)}, "
                                    f"not job {report.job} (another host gave it a new wire?); "
                                    "stopping: inspect the wire") from None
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
    return next_ord
