"""Numba kernels compiled ahead of time, so that a node starts without loading numba (no rclpy).

A package's kernel modules (for example coop_plant_sim.dynamics) are written as usual, with `@njit` functions and
a `SIGNATURES` table of their argument types. `python -m coop_common.aot PACKAGE...` (run by scripts/bootstrap.sh
after colcon build) compiles every listed kernel with numba.pycc into one extension module next to the installed
sources, `<package>/_kernels_aot_<tag>`, where the tag is a digest of the kernel modules' source text.

At import, `Kernels` loads the extension whose tag matches the source text it sits beside. Then the decorator is a
pass-through, numba is never imported, and each kernel name is bound to its compiled function behind a guard that
converts an argument of another dtype or layout (or a non-array) to the declared C-contiguous array, as numba's
typing would accept it, and refuses a wrong number of dimensions with a TypeError (the compiled code does not
check its arguments). Without a matching extension (edited sources, a build without this step, or the environment
asking for it) the kernels are numba's JIT dispatchers with their on-disk cache, exactly as written.

Both paths compile the same functions with the same LLVM pipeline and no fast-math, so they agree bit for bit
(test_aot_kernels). The compiled one saves a node start numba's import and its target context (0.3-0.65 s of CPU
for a controller on this host) and costs each call pycc's slower argument conversion and the guard
(docs/architecture.md, "Compiled kernels").
"""
from __future__ import annotations

import glob
import hashlib
import importlib
import os
import re
import sys

import numpy as np

PREFIX = "_kernels_aot_"
# NUMBA_DISABLE_JIT=1 runs the kernels as plain Python (scripts/mutate.py), COOP_AOT=0 asks for numba's JIT
OFF_ENV = ("NUMBA_DISABLE_JIT", "COOP_AOT")
_DTYPES = {"f8": np.dtype(np.float64), "b1": np.dtype(np.bool_), "i8": np.dtype(np.int64)}
_ARG = re.compile(r"(\w+)(\[[^\]]*\])?")


def disabled() -> bool:
    """True when the environment asks for the kernels as written (JIT, or plain Python)."""
    return os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0") or os.environ.get("COOP_AOT", "1") == "0"


def array_args(signature: str):
    """The array arguments of a signature such as "(f8[::1], f8[:,::1], f8, b1)": [(index, dtype, ndim), ...].
    Arrays are C-contiguous (`::1`), the layout numba's JIT compiles for the calls the packages make."""
    out = []
    for i, (kind, dims) in enumerate(_ARG.findall(signature)):
        if dims:
            out.append((i, _DTYPES[kind], dims.count(",") + 1))
    return out


def _coerced(name, args, arrays):
    args = list(args)
    for i, dtype, ndim in arrays:
        a = np.ascontiguousarray(args[i], dtype)
        if a.ndim != ndim:
            raise TypeError(f"{name}: argument {i} has {a.ndim} dimensions, the kernel takes {ndim}")
        args[i] = a
    return args


def guarded(name, fn, arrays, doc=None):
    """`fn` (compiled) behind a check of its array arguments: C-contiguous arrays of the declared dtype and number of
    dimensions pass as they are, others are converted (np.ascontiguousarray) or refused. `doc`: the kernel's."""
    def call(*args):
        for i, dtype, ndim in arrays:
            a = args[i]
            if type(a) is not np.ndarray or a.dtype is not dtype or a.ndim != ndim or not a.flags.c_contiguous:
                return fn(*_coerced(name, args, arrays))
        return fn(*args)
    call.__name__ = name
    call.__doc__ = doc
    return call


class Kernels:
    """The compiled kernels of one package: `modules` are its kernel modules, by their name in the package."""

    def __init__(self, package: str, modules):
        self.package = package
        self.modules = tuple(modules)
        self.here = os.path.dirname(importlib.import_module(package).__file__)
        self.tag = self._tag()
        self.signatures = {}
        self.compiled = None if disabled() else self._load()

    def _tag(self) -> str:
        h = hashlib.sha256()
        for m in self.modules:
            with open(os.path.join(self.here, m + ".py"), "rb") as f:
                h.update(f.read())
        h.update(np.__version__.encode())
        return h.hexdigest()[:16]

    @property
    def name(self) -> str:
        return f"{PREFIX}{self.tag}"

    def _load(self):
        try:
            return importlib.import_module(f"{self.package}.{self.name}")
        except ImportError:
            return None

    @property
    def njit(self):
        """numba's njit, or a pass-through decorator when the compiled kernels are loaded."""
        if self.compiled is None:
            from numba import njit
            return njit
        return lambda *a, **k: (lambda f: f)

    def bind(self, module_globals: dict, signatures: dict) -> None:
        """Record a kernel module's signatures and, with the compiled kernels loaded, bind each name to its
        compiled function (guarded)."""
        module = module_globals["__name__"].rsplit(".", 1)[-1]
        self.signatures[module] = dict(signatures)
        if self.compiled is None:
            return
        for name, sig in signatures.items():
            fn = getattr(self.compiled, f"{module}__{name}")
            module_globals[name] = guarded(name, fn, array_args(sig), module_globals[name].__doc__)

    def build(self) -> str:
        """Compile every kernel of the package into `<package>/_kernels_aot_<tag>` (numba.pycc) and remove the
        extensions of earlier sources. Run it with the kernels as JIT dispatchers (COOP_AOT=0). Returns the path."""
        import warnings

        from numba.core import sigutils
        from numba.core.errors import NumbaPendingDeprecationWarning, NumbaPerformanceWarning
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NumbaPendingDeprecationWarning)
            from numba.pycc import CC
        warnings.simplefilter("ignore", NumbaPerformanceWarning)     # the JIT path warns at its own first use
        cc = CC(self.name, importlib.import_module(self.package))
        cc.output_dir = self.here                       # target_cpu stays generic: the install may move hosts
        for module in self.modules:
            mod = importlib.import_module(f"{self.package}.{module}")
            for name, sig in self.signatures[module].items():
                dispatcher = getattr(mod, name)
                args, _ = sigutils.normalize_signature(sig)
                dispatcher.compile(args)
                cc.export(f"{module}__{name}", dispatcher.overloads[tuple(args)].signature)(dispatcher.py_func)
        for old in glob.glob(os.path.join(self.here, PREFIX + "*")):
            os.remove(old)
        cc.compile()
        return os.path.join(cc.output_dir, cc.output_file)


def main(argv=None) -> int:
    """`python -m coop_common.aot PACKAGE...`: compile the kernels of each package (its `kernels.KERNELS`)."""
    os.environ["COOP_AOT"] = "0"
    for package in (sys.argv[1:] if argv is None else argv):
        kernels = importlib.import_module(f"{package}.kernels").KERNELS
        print(f"[aot] {package}: {kernels.build()}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
