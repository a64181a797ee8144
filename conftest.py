"""Fixtures for every test path (repo root): an isolated DDS domain per test session, rclpy, and process cleanup by PID."""
import os
import signal
import subprocess
import tempfile

import pytest

from coop_common.ddsthreads import local_discovery_range


def session_domain(environ, pid: int) -> int:
    """One ROS domain per pytest session, in 100..199. The workers of one pytest-xdist run (scripts/test.sh) share
    the run's uid and take consecutive domains, so they never share one; a session without workers takes its pid's."""
    workers = int(environ.get("PYTEST_XDIST_WORKER_COUNT", "0"))
    if workers == 0:
        return 100 + pid % 100
    run = int(environ["PYTEST_XDIST_TESTRUNUID"], 16)
    worker = int(environ["PYTEST_XDIST_WORKER"].removeprefix("gw"))
    return 100 + (run % (100 // workers)) * workers + worker


# This host only: parallel sessions never cross-talk. With the project's Fast DDS profile (scripts/env.sh) that is
# the profile's own loopback UDPv4, taken as written (SYSTEM_DEFAULT).
os.environ["ROS_DOMAIN_ID"] = str(session_domain(os.environ, os.getpid()))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = local_discovery_range(os.environ)


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    """Under pytest-xdist (scripts/test.sh, --dist loadgroup) the tests spread one by one over the workers. A module
    whose tests share a module-scoped fixture stays on one worker, so that the fixture is built once: its tests get
    the module's xdist_group (as a module that shares a host resource names one itself)."""
    for item in items:
        shared = any(defs[-1].scope != "function" for defs in item._fixtureinfo.name2fixturedefs.values())
        if shared and item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(item.module.__name__))


@pytest.fixture
def rclpy_ctx():
    import rclpy
    rclpy.init()
    yield rclpy
    destroy_nodes_left()
    rclpy.try_shutdown()


def destroy_nodes_left():
    """Destroy every rclpy node still alive in this process: a test that failed before its own destroy_node leaves
    its nodes referenced by the failure's traceback, and with them the context's DDS participant. An in-process sim
    left so keeps its latched /sim/run on the domain, and every later sim of the session refuses to start (exit 5)."""
    import gc
    from rclpy.node import Node
    for obj in gc.get_objects():
        if isinstance(obj, Node):
            try:
                obj.destroy_node()
            except Exception:                 # already destroyed, or its context is gone: nothing left to free
                pass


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
