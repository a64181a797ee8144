"""Helpers shared by the graph-level tests."""
import time


def spin_until(executor, cond, timeout=30.0):
    end = time.monotonic() + timeout
    while not cond() and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)
    return cond()
