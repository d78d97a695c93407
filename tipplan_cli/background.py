"""Run one independent piece of the main job in a forked child process while the parent
goes on (the machine has two cores; the main job's plan without the lumen and its PNG
figures do not depend on what the parent does meanwhile).

POSIX ``fork`` only: the child starts with the parent's memory (imports, the target,
compiled solvers), so nothing is pickled on the way in; the result (or the exception)
comes back pickled through a pipe. Where fork is unavailable, or ``TIPPLAN_SERIAL=1``,
the work runs in the parent when its result is asked for: the same result either way.
"""

from __future__ import annotations

import multiprocessing
import os
import pickle
import sys
import time
from collections.abc import Callable
from typing import Any

SERIAL_ENV = "TIPPLAN_SERIAL"


def _child(fn: Callable[[], Any], conn: Any) -> None:
    wall, cpu = time.perf_counter(), time.process_time()
    try:
        value = fn()
        payload = (True, value)
    except BaseException as exc:  # noqa: BLE001 - every failure goes back to the parent
        payload = (False, exc)
    times = (time.perf_counter() - wall, time.process_time() - cpu)
    try:
        conn.send_bytes(pickle.dumps((*payload, times)))
    except Exception:  # noqa: BLE001 - an unpicklable result: the parent runs it itself
        conn.send_bytes(pickle.dumps((None, None, times)))
    finally:
        conn.close()


class Background:
    """``fn()`` started now in a child process; :meth:`result` waits for it.

    ``fork=False`` (or no fork on this system): ``fn()`` runs in :meth:`result`.

    Attributes: ``in_child``, whether a child was started; after :meth:`result`,
    ``wall_s`` and ``cpu_s``, the child's own time (or the parent's, when it ran here),
    and ``forked`` (whether a child did the work).
    """

    def __init__(self, fn: Callable[[], Any], *, fork: bool = True) -> None:
        self._fn = fn
        self._proc = None
        self.forked = False
        self.wall_s = self.cpu_s = 0.0
        if (not fork or os.environ.get(SERIAL_ENV) == "1"
                or multiprocessing.current_process().daemon
                or "fork" not in multiprocessing.get_all_start_methods()):
            return  # no fork here, or a daemonic worker that may not have children
        sys.stdout.flush()  # else the child would write the parent's buffered text again
        sys.stderr.flush()
        ctx = multiprocessing.get_context("fork")
        self._conn, child_conn = ctx.Pipe(duplex=False)
        proc = ctx.Process(target=_child, args=(fn, child_conn), daemon=True)
        try:
            proc.start()
        except OSError:  # no process to spare (limits): the parent does it
            self._conn.close()
            return
        finally:
            child_conn.close()
        self._proc = proc

    @property
    def in_child(self) -> bool:
        return self._proc is not None

    def _here(self) -> Any:
        wall, cpu = time.perf_counter(), time.process_time()
        try:
            return self._fn()
        finally:
            self.wall_s = time.perf_counter() - wall
            self.cpu_s = time.process_time() - cpu

    def result(self) -> Any:
        """The value ``fn()`` returned, or its exception raised here."""
        if self._proc is None:
            return self._here()
        try:
            ok, value, (self.wall_s, self.cpu_s) = pickle.loads(self._conn.recv_bytes())
        except EOFError:  # the child died without a word (killed): do it here
            ok, value = None, None
        finally:
            self._conn.close()
            self._proc.join()
        if ok is None:
            return self._here()
        self.forked = True
        if not ok:
            raise value
        return value
