"""Helpers shared by the graph-level tests."""
import time


def spin_until(executor, cond, timeout=30.0, poll=None):
    end = time.monotonic() + timeout
    while not cond() and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05 if poll is None else max(0.0, min(0.05, poll())))
    return cond()
