"""Fixtures for every test path (repo root): an isolated DDS domain per test session, rclpy, and process cleanup by PID."""
import os
import signal
import subprocess
import tempfile

import pytest

from coop_common.ddsthreads import local_discovery_range

# One ROS domain per pytest session, this host only: parallel sessions never cross-talk. With the project's Fast DDS
# profile (scripts/env.sh) that is the profile's own loopback UDPv4, taken as written (SYSTEM_DEFAULT).
os.environ["ROS_DOMAIN_ID"] = str(100 + os.getpid() % 100)
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = local_discovery_range(os.environ)


@pytest.fixture
def rclpy_ctx():
    import rclpy
    rclpy.init()
    yield rclpy
    rclpy.try_shutdown()


@pytest.fixture
def procs():
    """Start OS processes; each is killed by PID when the test ends, pass or fail. Output (stdout and stderr) goes
    to a file, never a pipe: a pipe nobody reads fills at 64 KiB and then blocks the node in its next log line, which
    stalls a lockstep graph. `p.stdout` reads that file from the start, so `p.stdout.read()` after `wait()` is the
    whole output and a read while it runs returns what is new since the last read."""
    started = []

    def start(argv, **kw):
        fd, path = tempfile.mkstemp(prefix="coop_proc_", suffix=".log")
        try:
            p = subprocess.Popen(argv, stdout=fd, stderr=subprocess.STDOUT, start_new_session=True, **kw)
            p.stdout = open(path, "rb")
        finally:
            os.close(fd)
            os.unlink(path)
        started.append(p)
        return p

    yield start
    for p in started:
        if p.poll() is None:
            try:
                os.killpg(p.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            p.wait()
        p.stdout.close()
