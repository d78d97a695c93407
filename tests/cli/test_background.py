"""The forked helper of the main job (tipplan_cli.background): same result as in-process,
errors come back, and the serial fallback."""

from __future__ import annotations

import os
import sys

import pytest

from tipplan_cli.background import SERIAL_ENV, Background

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="fork is POSIX")


def _work(n: int) -> tuple[int, int]:
    return os.getpid(), sum(k * k for k in range(n))


def test_the_child_does_the_work_and_returns_it():
    job = Background(lambda: _work(10_000))
    pid, value = job.result()
    assert job.in_child and job.forked
    assert pid != os.getpid()
    assert value == sum(k * k for k in range(10_000))
    assert job.wall_s >= 0 and job.cpu_s >= 0


def test_an_error_in_the_child_is_raised_in_the_parent():
    def fail() -> None:
        raise ValueError("no plan keeps the clearance")

    with pytest.raises(ValueError, match="no plan keeps the clearance"):
        Background(fail).result()


def test_serial_when_asked(monkeypatch):
    monkeypatch.setenv(SERIAL_ENV, "1")
    job = Background(lambda: _work(10))
    assert not job.in_child
    pid, value = job.result()
    assert pid == os.getpid() and value == 285 and not job.forked


def test_an_unpicklable_result_is_made_in_the_parent():
    job = Background(lambda: (os.getpid(), lambda: 1))
    pid, fn = job.result()
    assert pid == os.getpid() and fn() == 1 and not job.forked
