#!/usr/bin/env python3
"""Mutation check of the control cores: does a unit test fail when a law is wrong?

  scripts/with_env.sh python scripts/mutate.py [--jobs 2] [--only annr.py] [--json out.json]

For every arithmetic site inside a function of annr.py, annr_kernel.py, pid.py, erc.py and kinematics.py it makes
one mutant at a time: a sign flip (+ <-> -, unary minus dropped), a dropped term (a + b -> a,
a - b -> a) and a doubled term (a + b -> a + 2 * b). Each mutant is a copy of the package with that one
change, put first on PYTHONPATH, and the controller's unit tests run against it. A mutant is killed
when a test fails; survivors are listed with their line. Exit status: 0 (report only).
"""
from __future__ import annotations

import argparse
import ast
import concurrent.futures as cf
import json
import os
import shutil
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PKG = os.path.join(ROOT, "src", "coop_annr_controller", "coop_annr_controller")
TESTS = os.path.join(ROOT, "src", "coop_annr_controller", "test")
TARGETS = ("annr.py", "annr_kernel.py", "pid.py", "erc.py", "kinematics.py")


class Sites(ast.NodeVisitor):
    """Arithmetic nodes inside function bodies, in a stable order."""

    def __init__(self):
        self.sites, self.depth = [], 0

    def visit_FunctionDef(self, node):
        self.depth += 1
        self.generic_visit(node)
        self.depth -= 1

    def visit_BinOp(self, node):
        if self.depth and isinstance(node.op, (ast.Add, ast.Sub)):
            self.sites += [(node, "flip"), (node, "drop"), (node, "double")]
        self.generic_visit(node)

    def visit_UnaryOp(self, node):
        if self.depth and isinstance(node.op, ast.USub) and not isinstance(node.operand, ast.Constant):
            self.sites.append((node, "unary"))
        self.generic_visit(node)


def mutants(path):
    src = open(path).read()
    count = len(_sites(ast.parse(src)))
    for i in range(count):
        tree = ast.parse(src)
        node, kind = _sites(tree)[i]
        line = node.lineno
        before = ast.unparse(node)
        if kind == "flip":
            node.op = ast.Sub() if isinstance(node.op, ast.Add) else ast.Add()
            repl = node
        elif kind == "drop":
            repl = node.left
        elif kind == "double":
            node.right = ast.BinOp(left=ast.Constant(2.0), op=ast.Mult(), right=node.right)
            repl = node
        else:
            repl = node.operand
        _replace(tree, node, repl)
        yield dict(file=os.path.basename(path), line=line, kind=kind, site=before,
                   code=src.splitlines()[line - 1].strip(), source=ast.unparse(ast.fix_missing_locations(tree)))


def _sites(tree):
    v = Sites()
    v.visit(tree)
    return v.sites


def _replace(tree, old, new):
    if old is new:
        return
    for parent in ast.walk(tree):
        for field, value in ast.iter_fields(parent):
            if value is old:
                setattr(parent, field, new)
                return
            if isinstance(value, list):
                for j, item in enumerate(value):
                    if item is old:
                        value[j] = new
                        return


def run_one(m):
    with tempfile.TemporaryDirectory(prefix="coop_mut_") as tmp:
        dst = os.path.join(tmp, "coop_annr_controller")
        shutil.copytree(PKG, dst, ignore=shutil.ignore_patterns("__pycache__"))
        with open(os.path.join(dst, m["file"]), "w") as f:
            f.write(m["source"])
        # the compiled kernels (annr_kernel, kinematics.solve3) run as plain Python: the same arithmetic, and no
        # numba compilation of every mutant (~6 s each)
        env = dict(os.environ, PYTHONPATH=tmp + os.pathsep + os.environ.get("PYTHONPATH", ""),
                   PYTHONDONTWRITEBYTECODE="1", NUMBA_DISABLE_JIT="1")
        try:
            p = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", TESTS],
                               cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
            killed = p.returncode != 0
            how = "test failed" if killed else "survived"
        except subprocess.TimeoutExpired:
            killed, how = True, "timeout"
    return {k: v for k, v in m.items() if k != "source"} | {"killed": killed, "how": how}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--only", action="append", help="restrict to these target files")
    ap.add_argument("--json", help="write every result here")
    a = ap.parse_args(argv)
    todo = [m for t in (a.only or TARGETS) for m in mutants(os.path.join(PKG, t))]
    print(f"[mutate] {len(todo)} mutants of {', '.join(a.only or TARGETS)}", flush=True)
    with cf.ThreadPoolExecutor(a.jobs) as ex:
        results = list(ex.map(run_one, todo))
    survivors = [r for r in results if not r["killed"]]
    by_file = {}
    for r in results:
        k, n = by_file.get(r["file"], (0, 0))
        by_file[r["file"]] = (k + r["killed"], n + 1)
    for f, (k, n) in by_file.items():
        print(f"[mutate] {f}: {k}/{n} killed")
    for r in survivors:
        print(f"[mutate] SURVIVED {r['file']}:{r['line']} {r['kind']:6s} `{r['site']}`   in: {r['code']}")
    print(f"[mutate] {len(results) - len(survivors)}/{len(results)} killed, {len(survivors)} survived")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(results, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
