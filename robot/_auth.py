"""Who may command bends: the shared secret and the HMAC challenge-response at ``HELLO``.

Threat model and handshake are in ``docs/protocol.md`` (section 10). In short: on a
byte stream that can leave the machine (TCP, a serial-over-TCP bridge) the robot and the
host prove to each other that they hold the same secret, without sending it:

- the firmware draws a fresh nonce ``c`` for every connection; the host draws ``h``
  and sends it in ``HELLO <session> <h>``;
- the firmware answers with ``nonce=c`` and ``proof=HMAC(K, "robot|c|h|session")``;
  the host checks it (the robot is the one that knows K) and sends
  ``AUTH HMAC(K, "host|c|h|session")``; the firmware checks it and only then opens
  the session.

The secret K is read from a file (``TIPPLAN_ROBOT_SECRET_FILE`` or ``--secret-file``)
or the environment variable ``TIPPLAN_ROBOT_SECRET``; never from a command-line value,
which other local users can read in the process list.
"""

from __future__ import annotations

import hashlib
import hmac
import ipaddress
import os
import secrets
import stat
from collections.abc import Mapping
from pathlib import Path

from ._errors import RobotError

SECRET_ENV = "TIPPLAN_ROBOT_SECRET"
SECRET_FILE_ENV = "TIPPLAN_ROBOT_SECRET_FILE"
AUTH_SCHEME = "hmac-sha256"
MIN_SECRET_BYTES = 16
NONCE_HEX = 32  # 128-bit nonces
_PREFIX = "tipplan-auth-v2"


class AuthError(RobotError):
    """The shared secret is missing, malformed, or the other side does not know it."""


def load_secret(path: str | os.PathLike | None = None,
                env: Mapping[str, str] | None = None) -> bytes | None:
    """The shared secret, or None when none is configured.

    Parameters
    ----------
    path : a secret file (``--secret-file``); default ``$TIPPLAN_ROBOT_SECRET_FILE``
    env : environment to read (default ``os.environ``)

    The file's content (surrounding whitespace stripped) or ``$TIPPLAN_ROBOT_SECRET`` is
    the secret; at least :data:`MIN_SECRET_BYTES` bytes. A file readable by group or
    others is refused on POSIX, as ssh does with private keys.

    Raises
    ------
    AuthError
        Unreadable, too short, or too widely readable.
    """
    env = os.environ if env is None else env
    file = path if path is not None else env.get(SECRET_FILE_ENV) or None
    if file is not None:
        p = Path(file)
        try:
            mode = p.stat().st_mode
            raw = p.read_bytes()
        except OSError as exc:
            raise AuthError(f"secret file {p}: cannot read ({exc.strerror})") from None
        if stat.S_ISDIR(mode):
            raise AuthError(f"secret file {p} is a folder; give the file holding the secret")
        if os.name == "posix" and mode & 0o077:
            raise AuthError(f"secret file {p} is readable by other users (mode "
                            f"{stat.S_IMODE(mode):03o}); run: chmod 600 {p}")
        secret, where = raw.strip(), f"secret file {p}"
    elif env.get(SECRET_ENV):
        secret, where = env[SECRET_ENV].strip().encode("utf-8"), f"${SECRET_ENV}"
    else:
        return None
    if len(secret) < MIN_SECRET_BYTES:
        raise AuthError(f"{where}: the secret has {len(secret)} bytes, at least "
                        f"{MIN_SECRET_BYTES} are needed; make one with: "
                        "python3 -c 'import secrets; print(secrets.token_hex(32))'")
    return secret


def new_nonce() -> str:
    """A fresh random nonce, :data:`NONCE_HEX` hex digits (OS entropy)."""
    return secrets.token_hex(NONCE_HEX // 2)


def proof(secret: bytes, role: str, robot_nonce: str, host_nonce: str, session: str) -> str:
    """``HMAC-SHA256(secret, prefix|role|robot_nonce|host_nonce|session)``, hex.

    ``role`` is ``"robot"`` (the firmware's proof) or ``"host"``; binding both nonces,
    the role and the session makes a recorded proof useless on any other connection.
    """
    msg = "|".join((_PREFIX, role, robot_nonce, host_nonce, session)).encode("ascii")
    return hmac.new(secret, msg, hashlib.sha256).hexdigest()


def proof_matches(expected: str, given: str) -> bool:
    """Constant-time comparison of two hex proofs."""
    return hmac.compare_digest(expected.encode("ascii", "replace"),
                               given.encode("ascii", "replace"))


def is_loopback(host: str) -> bool:
    """True for ``localhost`` and loopback addresses (127.0.0.0/8, ::1)."""
    name = host.strip("[]").lower()
    if name == "localhost":
        return True
    try:
        return ipaddress.ip_address(name).is_loopback
    except ValueError:
        return False


def url_host(url: str) -> str | None:
    """The host of a ``socket://`` or ``rfc2217://`` URL, else None (a local device)."""
    for scheme in ("socket://", "rfc2217://"):
        if url.startswith(scheme):
            rest = url[len(scheme):].split("?", 1)[0]
            host, _, _ = rest.rpartition(":")
            return host or rest
    return None
