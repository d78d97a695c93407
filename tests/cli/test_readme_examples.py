"""The README's send example, then its closed-loop example, pasted in that order into a
shell as a user would (issue 21): both run to the end on the virtual robot."""

from __future__ import annotations

import re
import shlex
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tipplan_cli.main import main

REPO = Path(__file__).resolve().parents[2]


def _first_block_after(text: str, heading: str) -> list[str]:
    """The command lines of the first bash block under ``heading`` (comments dropped)."""
    section = text[text.index(heading):]
    block = re.search(r"```bash\n(.*?)```", section, re.S).group(1)
    lines = [line.split("  #")[0].strip() for line in block.splitlines()]
    return [line for line in lines if line and not line.startswith("#")]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _argv(line: str, port: int) -> list[str]:
    words = shlex.split(line.replace("5555", str(port)).rstrip("&").strip())
    assert words[0] == "plan-tip", line
    return [sys.executable, "-m", "tipplan_cli.main", *words[1:]]


def test_send_then_closed_loop_examples_run(tmp_path):
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    send = _first_block_after(readme, "### Send to the robot")
    closed = _first_block_after(readme, "### Closed loop")
    assert send[0].startswith("plan-tip firmware-sim") and send[0].endswith("&")
    assert len(send) == 2 and len(closed) == 1
    # the main job first, as the README's Usage has it (its default output folder)
    assert main(["--no-report", "--out", str(tmp_path / "plan-tip-out")]) == 0
    port = _free_port()
    env = {"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin"}
    robot = subprocess.Popen(_argv(send[0], port), cwd=tmp_path, env=env,
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 120
        while True:  # until the virtual robot listens
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                if time.monotonic() > deadline or robot.poll() is not None:
                    pytest.fail("the virtual robot did not start")
                time.sleep(0.2)
        for line in (send[1], closed[0]):
            proc = subprocess.run(_argv(line, port), cwd=tmp_path, env=env,
                                  capture_output=True, text=True, timeout=600, check=False)
            assert proc.returncode == 0, (line, proc.stderr[-2000:])
            assert "done" in proc.stdout and "turn the shaft" in proc.stdout
    finally:
        robot.terminate()
        robot.wait(timeout=30)
