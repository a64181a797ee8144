"""Message authentication for the commands and estimates of one run (no ROS).

Every run may have a secret key that never travels on a topic. The operator (or `graph`) writes it into a file
readable only by its owner (`coop_key`, `create_key`); the sim and every controller read it by parameter
(`auth_key_file`). A command or an estimate then carries a keyed MAC (BLAKE2b, RFC 7693, from hashlib, 16 bytes)
over its run id, writer instance, stamp and payload. The sim rejects and counts an effort command without a valid
MAC before it can bind an arm; a controller does the same for a peer's estimate before the exchange sees it.

What the key protects against: a process on the DDS domain that copies the run id from the latched /sim/run and
publishes commands or estimates (a take-over of an arm or of the exchange). What it does not: reading the traffic
(nothing is encrypted), replaying a captured message (a replay names a step that is already answered, so the
command gate and the exchange drop it as a duplicate), a process that can read the key file, and denial of
service by flooding. SROS2 (DDS Security: authentication, access control and encryption) is the answer on a system
ROS 2 install; it is not in these wheels.

Without a key file the graph runs unauthenticated, as before, and each node says so in one warning line.
"""
from __future__ import annotations

import hashlib
import hmac
import os
import secrets
import stat
import struct

import numpy as np

from .spec import Spec

KEY_BYTES = 32
MAC_BYTES = 16
_COMMAND = b"coop.command"
_ESTIMATE = b"coop.estimate"


SPECS = [
    Spec(
        "auth_key_file",
        "",
        "the run's secret key (coop_key PATH; mode 0600): commands and estimates are signed with it and "
        "checked against it. Every node of a run needs the same file; empty: unauthenticated (one warning)",
    ),
]
UNAUTHENTICATED_WARNING = ("no auth_key_file: commands and estimates are not authenticated; any process on this "
                           "DDS domain that copies the run id can drive an arm (create a key with coop_key)")


class AuthError(ValueError):
    """A key file that cannot be used (missing, readable by others, malformed)."""


def create_key(path: str) -> str:
    """A new random key in a new file `path` (mode 0600; refuses to overwrite). Returns the path."""
    path = os.path.abspath(path)
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        raise AuthError(f"key file {path} exists: never overwritten (remove it or choose another)") from None
    except OSError as exc:
        raise AuthError(f"key file {path}: {exc.strerror}") from None
    with os.fdopen(fd, "w") as f:
        f.write(secrets.token_hex(KEY_BYTES) + "\n")
    return path


def load_key(path: str) -> bytes:
    """The key in `path`: a regular file of one hex line, not readable or writable by group or others."""
    try:
        st = os.stat(path)
    except OSError as exc:
        raise AuthError(f"auth_key_file '{path}': {exc.strerror}") from None
    if not stat.S_ISREG(st.st_mode):
        raise AuthError(f"auth_key_file '{path}': not a regular file")
    if st.st_mode & 0o077:
        raise AuthError(f"auth_key_file '{path}': mode {stat.S_IMODE(st.st_mode):o} lets group or others read it "
                        "(chmod 600)")
    with open(path) as f:
        text = f.read().strip()
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise AuthError(f"auth_key_file '{path}': not a hex key (create one with coop_key)") from None
    if len(key) != KEY_BYTES:
        raise AuthError(f"auth_key_file '{path}': {len(key)} bytes, expected {KEY_BYTES}")
    return key


def _floats(values) -> bytes:
    return np.asarray(values, dtype="<f8").tobytes()


def _text(s: str) -> bytes:
    b = s.encode()
    return struct.pack("<I", len(b)) + b


class Authenticator:
    """Signs and verifies one run's commands and estimates. `key` None: unauthenticated (every MAC is empty and
    every message verifies), the behaviour without a key file."""

    def __init__(self, key: bytes | None):
        self.key = key
        self.rejected = 0

    @property
    def enabled(self) -> bool:
        return self.key is not None

    def _mac(self, person: bytes, *parts: bytes) -> bytes:
        h = hashlib.blake2b(key=self.key, digest_size=MAC_BYTES, person=person)
        for p in parts:
            h.update(p)
        return h.digest()

    def command_mac(self, run_id: str, instance: int, stamp_ns: int, names, effort) -> bytes:
        """The MAC of an effort command (its stamp names the answered step)."""
        if self.key is None:
            return b""
        joined = _text("\x1f".join(names))
        return self._mac(_COMMAND, _text(run_id), struct.pack("<Qq", instance, stamp_ns), joined, _floats(effort))

    def estimate_mac(self, run_id: str, instance: int, arm: int, step: int, pose, pose_rate, base) -> bytes:
        """The MAC of an arm's estimate (Eqs. 3-4) for its peers: what a peer uses (the step, not the stamp)."""
        if self.key is None:
            return b""
        head = struct.pack("<QIQ", instance, arm, step)
        return self._mac(_ESTIMATE, _text(run_id), head, _floats(pose), _floats(pose_rate), _floats(base))

    def command_ok(self, run_id, instance, stamp_ns, names, effort, mac) -> bool:
        """Whether `mac` is this key's MAC of the command (a payload that cannot even be hashed is not); counts a
        failure. Always True without a key."""
        if self.key is None:
            return True
        try:
            expected = self.command_mac(run_id, int(instance), int(stamp_ns), list(names), effort)
        except (TypeError, ValueError, OverflowError):
            expected = b""
        return self.verify(expected, mac)

    def estimate_ok(self, run_id, instance, arm, step, pose, pose_rate, base, mac) -> bool:
        """Whether `mac` is this key's MAC of the estimate; counts a failure. Always True without a key."""
        if self.key is None:
            return True
        try:
            expected = self.estimate_mac(run_id, int(instance), int(arm), int(step), pose, pose_rate, base)
        except (TypeError, ValueError, OverflowError):
            expected = b""
        return self.verify(expected, mac)

    def verify(self, expected: bytes, got) -> bool:
        """True if `got` is `expected` (constant time); counts a failure."""
        if self.key is None:
            return True
        if expected and hmac.compare_digest(expected, bytes(got)):
            return True
        self.rejected += 1
        return False


def _stamp_ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def command_authentic(auth: Authenticator, m) -> bool:
    """Whether an EffortCommand (an rclpy message or a decoded one with the same fields) carries a valid MAC."""
    return auth.command_ok(m.run_id, m.instance, _stamp_ns(m.header.stamp), m.name, list(m.effort), bytes(m.mac))


def estimate_authentic(auth: Authenticator, m) -> bool:
    """Whether an ArmEstimate (an rclpy message or a decoded one with the same fields) carries a valid MAC."""
    return auth.estimate_ok(m.run_id, m.instance, m.arm, m.step, list(m.pose), list(m.pose_rate),
                            list(m.base_estimate), bytes(m.mac))


def from_file(path: str) -> Authenticator:
    """The run's authenticator: from the key file, or unauthenticated when `path` is empty."""
    if not path:
        return Authenticator(None)
    return Authenticator(load_key(path))


def main(argv=None) -> int:
    """`coop_key PATH`: write a new run key into PATH (mode 0600), for `-p auth_key_file:=PATH` on every node."""
    import argparse
    import sys
    ap = argparse.ArgumentParser(prog="coop_key", description=main.__doc__)
    ap.add_argument("path", help="the key file to create (never overwritten)")
    a = ap.parse_args(argv)
    try:
        print(create_key(a.path))
    except AuthError as exc:
        print(f"coop_key: {exc}", file=sys.stderr)
        return 2
    return 0
