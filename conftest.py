"""Fixtures for every test path (repo root): an isolated DDS domain per test session, rclpy, and process cleanup by PID."""
import os
import signal
import subprocess

import pytest

# One ROS domain per pytest session, localhost only: parallel sessions never cross-talk.
os.environ["ROS_DOMAIN_ID"] = str(100 + os.getpid() % 100)
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"


@pytest.fixture
def rclpy_ctx():
    import rclpy
    rclpy.init()
    yield rclpy
    rclpy.try_shutdown()


@pytest.fixture
def procs():
    """Start OS processes; each is killed by PID when the test ends, pass or fail."""
    started = []

    def start(argv, **kw):
        p = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True, **kw)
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
