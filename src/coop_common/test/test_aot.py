"""coop_common.aot alone: the signature table, the guard in front of a compiled kernel, and the rule that only an
extension built from the sources beside it is loaded (a toy package compiled in tmp_path)."""
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from coop_common import aot

F8 = np.dtype(np.float64)


def test_array_args_reads_the_dimensions_of_each_array_argument():
    got = aot.array_args("(f8[::1], f8[:,::1], f8, b1[::1], i8, b1)")
    assert got == [(0, F8, 1), (1, F8, 2), (3, np.dtype(bool), 1)]
    assert aot.array_args("(f8, f8)") == []


def test_the_guard_passes_exact_arrays_converts_others_and_refuses_a_wrong_dimension():
    """The compiled code reads its arrays as C-contiguous float64 / bool without checking: anything else reaching
    it would be read as raw memory."""
    seen = []

    def kernel(*args):
        seen.append(args)
        return len(args)

    call = aot.guarded("kernel", kernel, aot.array_args("(f8[::1], f8, b1[::1])"))
    a, flags = np.zeros(3), np.array([True, False])
    assert call(a, 2.0, flags) == 3
    assert seen[-1][0] is a and seen[-1][2] is flags                  # passed as they are
    call([1, 2, 3], 2.0, [1, 0])
    x, _, b = seen[-1]
    assert x.dtype == F8 and x.tolist() == [1.0, 2.0, 3.0] and b.dtype == bool and b.tolist() == [True, False]
    call(np.arange(3), 2.0, flags)                                    # an int array becomes float64
    assert seen[-1][0].dtype == F8
    strided = np.arange(6.0)[::2]
    call(strided, 2.0, flags)                                         # a strided view becomes a contiguous copy
    assert seen[-1][0].flags.c_contiguous and seen[-1][0].tolist() == [0.0, 2.0, 4.0]
    with pytest.raises(TypeError, match="kernel: argument 0 has 2 dimensions, the kernel takes 1"):
        call(np.zeros((3, 3)), 2.0, flags)
    assert len(seen) == 4                                             # the refused call never reached the kernel


TOY = '''
from .kernels import KERNELS
njit = KERNELS.njit


@njit(cache=True)
def axpy(a, x, y):
    out = np.empty(x.shape[0])
    for i in range(x.shape[0]):
        out[i] = a * x[i] + y[i]
    return out


SIGNATURES = {"axpy": "(f8, f8[::1], f8[::1])"}
KERNELS.bind(globals(), SIGNATURES)
'''
PROBE = ("import sys, numpy as np; from toypkg import toy; from toypkg.kernels import KERNELS; "
         "print(KERNELS.compiled is not None, 'numba' in sys.modules, toy.axpy(2.0, np.arange(3.0), [1, 1, 1]))")


def _run(args, root, **env):
    e = {k: v for k, v in os.environ.items() if k not in aot.OFF_ENV}
    e.update(PYTHONPATH=root + os.pathsep + os.environ.get("PYTHONPATH", ""), **env)
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=240, env=e, cwd=root)


def test_a_built_extension_is_loaded_without_numba_until_its_source_changes(tmp_path):
    pkg = tmp_path / "toypkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "kernels.py").write_text("from coop_common.aot import Kernels\nKERNELS = Kernels(__package__, ('toy',))\n")
    (pkg / "toy.py").write_text("import numpy as np\n" + textwrap.dedent(TOY))
    root = str(tmp_path)
    before = _run(["-c", PROBE], root)
    assert before.stdout.split()[:2] == ["False", "True"], before.stderr          # no extension yet: numba's JIT
    built = _run(["-m", "coop_common.aot", "toypkg"], root)
    assert built.returncode == 0, built.stderr
    assert [f.name.startswith(aot.PREFIX) for f in pkg.iterdir()].count(True) == 1
    after = _run(["-c", PROBE], root)
    assert after.stdout.split() == ["True", "False", "[1.", "3.", "5.]"], after.stderr   # compiled, numba never loaded
    assert _run(["-c", PROBE], root, COOP_AOT="0").stdout.split()[:2] == ["False", "True"]
    assert _run(["-c", PROBE], root, NUMBA_DISABLE_JIT="1").stdout.split()[:2] == ["False", "True"]
    with open(pkg / "toy.py", "a") as f:
        f.write("# an edit after the build\n")
    stale = _run(["-c", PROBE], root)
    assert stale.stdout.split() == ["False", "True", "[1.", "3.", "5.]"], stale.stderr   # the edited source runs
