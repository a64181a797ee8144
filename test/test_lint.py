"""Lint: ruff (pinned in requirements-py.txt) with the workspace's ruff.toml (125 columns, pyflakes, pycodestyle)."""
import os
import shutil
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_ruff_is_clean():
    exe = shutil.which("ruff", path=os.path.dirname(sys.executable)) or shutil.which("ruff")
    assert exe, "ruff is not installed: re-run make bootstrap (requirements-py.txt)"
    p = subprocess.run([exe, "check", "--output-format", "concise", "--no-cache", "."], cwd=ROOT,
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stdout[-4000:] + p.stderr[-2000:]
