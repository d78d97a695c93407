"""Opening the port does not reset the board: no DTR/RTS drop, HUPCL cleared (tested on a pty)."""

from __future__ import annotations

import os

import pytest

from robot import LinkError, clear_hupcl, open_port

termios = pytest.importorskip("termios", reason="termios (POSIX ttys) is needed for this test")
fcntl = pytest.importorskip("fcntl", reason="fcntl (POSIX) is needed for this test")


@pytest.fixture
def pty_pair():
    if not hasattr(os, "openpty"):
        pytest.skip("no pseudo-terminals on this platform")
    master, slave = os.openpty()
    attrs = termios.tcgetattr(slave)
    attrs[2] |= termios.HUPCL  # as a fresh serial device would have it
    termios.tcsetattr(slave, termios.TCSANOW, attrs)
    yield master, slave, os.ttyname(slave)
    os.close(master)
    os.close(slave)


def test_open_clears_hupcl_and_it_stays_cleared_after_close(pty_pair):
    _, slave, path = pty_pair
    assert termios.tcgetattr(slave)[2] & termios.HUPCL
    port = open_port(path)
    assert termios.tcgetattr(port.fd)[2] & termios.HUPCL == 0
    port.close()
    # closing did not restore it: the next open finds DTR where it was
    assert termios.tcgetattr(slave)[2] & termios.HUPCL == 0


def test_open_never_drops_dtr_or_rts(pty_pair, monkeypatch):
    _, _, path = pty_pair
    calls = []
    real_ioctl = fcntl.ioctl

    def recording_ioctl(fd, request, *args):
        calls.append(request)
        return real_ioctl(fd, request, *args)

    monkeypatch.setattr(fcntl, "ioctl", recording_ioctl)
    port = open_port(path)
    port.close()
    clear_bits = getattr(termios, "TIOCMBIC", 0x5417)
    set_all = getattr(termios, "TIOCMSET", 0x5418)
    assert clear_bits not in calls and set_all not in calls  # no line is ever lowered


def test_non_tty_urls_open_without_termios():
    port = open_port("loop://")
    assert clear_hupcl(port) is False
    port.write(b"x\n")
    assert port.read(2) == b"x\n"
    port.close()


def test_bad_port_names_the_url():
    with pytest.raises(LinkError, match="cannot open port '/dev/does-not-exist'"):
        open_port("/dev/does-not-exist")
