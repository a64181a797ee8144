"""The node runtime's own ends, with real processes: a refused node's teardown is bounded, and SIGUSR1 writes
every thread's stack."""
import re
import subprocess
import sys

from coop_common.runtime import STACKS_SIGNAL

REFUSING = """
import sys, time
import rclpy.node
from coop_common import runtime
runtime.TEARDOWN_LIMIT = 0.5


class Refusing(rclpy.node.Node):
    def __init__(self):
        super().__init__("refusing")
        runtime.build_or_destroy(self, self.build)

    def build(self):
        raise ValueError("gains.eta = -1.0: must be >= 0")

    def destroy_node(self):
        {destroy}


node = runtime.make_node(Refusing, "refusing: invalid parameters")
sys.exit(2 if node is None else 1)
"""


def _refuse(destroy):
    return subprocess.run([sys.executable, "-c", REFUSING.format(destroy=destroy)], capture_output=True, text=True,
                          timeout=60)


def test_a_refused_node_whose_teardown_hangs_still_exits_2_and_says_where():
    r = _refuse("time.sleep(3600)                                   # a middleware hang that releases the GIL")
    assert r.returncode == 2, r.stderr
    first = r.stderr.splitlines()[0]                # the node's own line never came: the guard's names the refusal
    assert first == ("exit guard: still running 0.5 s after the refusal (gains.eta = -1.0: must be >= 0) (in: "
                     "destroying the node); exiting with code 2"), r.stderr
    assert "in destroy_node" in r.stderr, r.stderr                              # the hung thread's stack


def test_a_refused_node_that_tears_down_in_time_writes_its_one_line_only():
    r = _refuse("super().destroy_node()")
    assert r.returncode == 2 and r.stderr.splitlines() == ["refusing: invalid parameters: gains.eta = -1.0: must be "
                                                           ">= 0"], r.stderr


def test_sigusr1_writes_every_thread_s_stack_and_the_node_goes_on():
    body = ("import sys, threading, time\nfrom coop_common import runtime\nruntime.init([])\n"
            "threading.Thread(target=time.sleep, args=(30,), name='worker', daemon=True).start()\n"
            "print('up', flush=True)\nfor _ in range(300):\n    time.sleep(0.01)\nsys.exit(0)\n")
    p = subprocess.Popen([sys.executable, "-c", body], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline() == "up\n"
        p.send_signal(STACKS_SIGNAL)
        out, err = p.communicate(timeout=60)
    finally:
        p.kill()
    assert p.returncode == 0, err
    assert err.count("Thread 0x") + err.count("Current thread 0x") == 2, err     # the main thread and the worker
    main = err.split("Current thread 0x")[1].split("Thread 0x")[0]                  # the main thread's section
    # where the main thread was: the signal lands after the `print` (line 5), in the loop (6) or in its sleep (7)
    assert re.search(r'File "<string>", line [567] in <module>', main), err
