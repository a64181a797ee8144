"""The exit guard with real processes: one whose teardown waits for ever (GIL released) ends with its own code and
says where it waited; one that waits holding the GIL is reported by the backstop, then ended by the native timer
with its code; one that exits in time is untouched; after SIGINT, a loop that never stops is ended with a failure,
and one that reaches its stop keeps its code; a loop that does not come back is reported once and not ended."""
import signal
import subprocess
import sys
import time

ARMED = """
import sys, time
from coop_common.exitguard import ExitGuard
g = ExitGuard(limit=0.5, backstop=1.0)
g.arm(code=lambda: 3)
g.at("{step}")
{body}
sys.exit(0)
"""


def _run(step, body):
    return subprocess.run([sys.executable, "-c", ARMED.format(step=step, body=body)], capture_output=True, text=True,
                          timeout=60)


def test_a_teardown_that_waits_for_ever_ends_with_the_nodes_code_and_says_where():
    r = _run("destroying the node", "time.sleep(3600)")
    assert r.returncode == 3, r
    assert "exit guard: still running 0.5 s after the node's work ended (in: destroying the node); exiting with " \
           "code 3" in r.stderr
    assert 'File "<string>", line 7 in <module>' in r.stderr   # the sleep's line


def test_a_wait_that_holds_the_gil_is_reported_by_the_backstop_then_ended_with_the_nodes_code():
    """The watcher thread cannot run while the GIL is held (its line never comes); faulthandler's C thread writes the
    stacks at limit + backstop (1.5 s), and the native timer ends the process `grace` (1 s) later with code 3."""
    body = "import re\nre.fullmatch(r'(a+)+$', 'a' * 64 + 'b')"              # the regex engine never releases the GIL
    start = time.monotonic()
    r = subprocess.run([sys.executable, "-c", ARMED.format(step="in C", body=body)], capture_output=True, text=True,
                       timeout=60)
    took = time.monotonic() - start
    lines = r.stderr.splitlines()
    assert r.returncode == 3 and 2.5 <= took < 20.0, (r.returncode, took, lines)
    assert lines[0] == "Timeout (0:00:01.500000)!" and 'File "<string>", line 8 in <module>' in r.stderr, lines
    assert not any("exit guard" in ln for ln in lines), lines


def test_the_native_exit_needs_no_gil_and_can_be_disarmed():
    body = "import ctypes\nfrom coop_common.exitguard import NativeExit\nn = NativeExit({t}, 7)\n{cancel}" \
           "ctypes.PyDLL(None).sleep(2)\nprint('slept', flush=True)"                # a C call that keeps the GIL
    fired = subprocess.run([sys.executable, "-c", body.format(t=0.2, cancel="")], capture_output=True, text=True,
                           timeout=60)
    assert fired.returncode == 7 and "slept" not in fired.stdout, fired
    kept = subprocess.run([sys.executable, "-c", body.format(t=0.2, cancel="n.cancel()\n")], capture_output=True,
                          text=True, timeout=60)
    assert kept.returncode == 0 and "slept" in kept.stdout, kept


def test_a_process_that_exits_in_time_keeps_its_code_and_writes_nothing():
    r = _run("done", "pass")
    assert r.returncode == 0 and r.stderr == "", r


WATCHED = """
import signal, sys, threading, time
from coop_common.exitguard import ExitGuard, SignalWatch
stop = threading.Event()
signal.signal(signal.SIGINT, lambda *_: stop.set())
guard = ExitGuard(limit=0.5, backstop=1.0, what="SIGINT/SIGTERM")
SignalWatch(guard, code=lambda: 1)
print("ready", flush=True)
{body}
sys.exit(0)
"""


def _signalled(body):
    p = subprocess.Popen([sys.executable, "-c", WATCHED.format(body=body)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    assert p.stdout.readline() == "ready\n"
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    return p.returncode, err


def test_a_signalled_process_whose_loop_never_stops_is_ended_with_a_failure_and_its_stacks():
    rc, err = _signalled("threading.Event().wait()")              # the loop never looks at `stop`
    assert rc == 1, err
    assert "still running 0.5 s after SIGINT/SIGTERM (in: waiting for the node to stop); exiting with code 1" in err
    assert 'File "<string>", line 9 in <module>' in err            # where the loop waits


def test_a_signalled_process_that_reaches_its_stop_cancels_the_guard_and_keeps_its_code():
    rc, err = _signalled("stop.wait()\nguard.cancel()\ntime.sleep(2.0)")   # longer than limit + backstop
    assert rc == 0 and err == "", err


def test_a_loop_that_does_not_come_back_is_reported_once_with_its_stack_and_is_not_ended():
    body = "from coop_common.exitguard import LoopWatch\nw = LoopWatch(0.3)\ntime.sleep(2.0)\n"
    r = subprocess.run([sys.executable, "-c", "import sys, time\n" + body + "sys.exit(0)"], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0, r
    assert r.stderr.count("loop watch: the node's loop has not come back for") == 1, r.stderr
    assert 'File "<string>", line 4 in <module>' in r.stderr                   # the sleep


def test_a_stopped_loop_watch_reports_nothing():
    body = "from coop_common.exitguard import LoopWatch\nw = LoopWatch(0.5)\nw.stop()\ntime.sleep(1.0)\n"
    r = subprocess.run([sys.executable, "-c", "import sys, time\n" + body + "sys.exit(0)"], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0 and r.stderr == "", r
