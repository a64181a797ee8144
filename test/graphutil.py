"""Helpers shared by the graph-level tests."""
import subprocess
import time

import pytest


def exe(pkg, name):
    """An installed executable's path (what `ros2 run pkg name` starts): coop_bringup.graph.executable."""
    from coop_bringup.graph import executable
    return executable(pkg, name)[0]


def cfg(pkg, name):
    """An installed config file: coop_bringup.graph.config."""
    from coop_bringup.graph import config
    return config(pkg, name)


def spin_until(executor, cond, timeout=30.0, poll=None):
    end = time.monotonic() + timeout
    while not cond() and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05 if poll is None else max(0.0, min(0.05, poll())))
    return cond()


class ProgressWatch:
    """The sim's /sim/progress as data (coop_bringup.progress), in this test's rclpy context."""

    def __init__(self, rclpy):
        from coop_bringup.progress import ProgressNode
        from coop_common.runtime import make_executor
        self.samples = []
        self.node = ProgressNode(self.samples.append)
        self.ex = make_executor()
        self.ex.add_node(self.node)

    def until_t(self, t: float, timeout: float, stop=lambda: False) -> bool:
        """Spin until the run reports sim time >= t (True), or `stop()`, or the timeout."""
        spin_until(self.ex, lambda: stop() or (self.samples and self.samples[-1]["t"] >= t), timeout)
        return bool(self.samples) and self.samples[-1]["t"] >= t

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()


def distinct_steps(bag, period_ns=4_000_000):
    """{topic: (messages, distinct steps)} of a bag, steps from each raw message's stamp: a lockstep re-send
    (the sim re-publishes a state nobody answered for resend_period) is a second message of the same step."""
    from coop_recorder.bagio import read_raw
    from coop_common import contract as C
    from coop_common.flow import stamp_ns
    seen, n = {}, {}
    for topic, _, _, data in read_raw(bag):
        if C.is_view_topic(topic) or topic in C.SIDE_TOPIC_TYPES:   # 3D views, /diagnostics: not one per step
            continue
        n[topic] = n.get(topic, 0) + 1
        seen.setdefault(topic, set()).add(stamp_ns(data) // period_ns)
    return {t: (n[t], len(seen[t])) for t in n}


def where(p) -> str:
    """Where each thread of a running node waits, its Python stacks (runtime.STACKS_SIGNAL) and the end of its
    output (a hang must say where it is); with gdb on the machine also every thread's native stack (a wait inside
    C++ that holds the GIL shows only there)."""
    from coop_common import rtsched
    from coop_common.runtime import STACKS_SIGNAL
    threads = [f"{u.tid} {u.name} {u.state} {u.wchan}" for u in rtsched.thread_use(p.pid)]
    p.send_signal(STACKS_SIGNAL)
    time.sleep(1.0)                                     # faulthandler writes from the signal handler
    return f"pid {p.pid} threads: {threads}; output: {p.stdout.read()[-6000:]!r}{native_stacks(p.pid)}"


def native_stacks(pid: int, limit: int = 6000) -> str:
    """`thread apply all bt` of a live process through gdb (empty without gdb or if it cannot attach in 60 s)."""
    import shutil
    if shutil.which("gdb") is None:
        return ""
    try:
        r = subprocess.run(["gdb", "-p", str(pid), "-batch", "-nx", "-ex", "thread apply all bt 25"],
                           capture_output=True, text=True, timeout=60)
    except subprocess.TimeoutExpired:
        return "; gdb could not attach within 60 s"
    frames = [ln for ln in r.stdout.splitlines() if ln.startswith(("#", "Thread "))]
    return "; native stacks:\n" + "\n".join(frames)[-limit:]


def wait_or_explain(p, timeout):
    """p's exit code; if it has not exited after `timeout` s, kill it and fail saying where it waited."""
    try:
        return p.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        why = where(p)
        p.kill()
        pytest.fail(f"still running after {timeout} s more: {why}")
