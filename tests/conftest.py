"""Shared test fixtures: where ../shared is, and hypothesis settings."""

from __future__ import annotations

import contextlib
import socket
import threading
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"

settings.register_profile(
    "tipplan", max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile("tipplan")


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    """The sibling ../shared folder; skips the test when it is absent."""
    if not (SHARED / "docs" / "model.md").is_file():
        pytest.skip(f"../shared is absent ({SHARED}); it holds the real meshes and references")
    return SHARED


@pytest.fixture
def serve_robot():
    """Start virtual firmwares on loopback TCP: ``serve_robot(firmware) -> socket:// URL``.

    Every server started is stopped when the test ends.
    """
    from robot import serve_tcp

    running: list[tuple[threading.Event, threading.Thread]] = []

    def start(firmware) -> str:
        stop, ready = threading.Event(), []
        t = threading.Thread(target=serve_tcp, args=(firmware, "127.0.0.1", 0),
                             kwargs={"stop": stop, "on_ready": ready.append}, daemon=True)
        t.start()
        while not ready:
            stop.wait(0.01)
        running.append((stop, t))
        return ready[0]

    yield start
    for stop, t in running:
        stop.set()
        t.join(5)


@pytest.fixture
def silent_robot_url():
    """socket:// URL of a server that accepts connections and never answers."""
    srv = socket.create_server(("127.0.0.1", 0))
    srv.settimeout(0.05)
    conns: list[socket.socket] = []
    stop = threading.Event()

    def accept() -> None:
        while not stop.is_set():
            with contextlib.suppress(TimeoutError):
                conns.append(srv.accept()[0])

    t = threading.Thread(target=accept, daemon=True)
    t.start()
    yield f"socket://127.0.0.1:{srv.getsockname()[1]}"
    stop.set()
    t.join(5)
    srv.close()
    for c in conns:
        c.close()
