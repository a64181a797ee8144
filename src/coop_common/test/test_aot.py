"""coop_common.aot alone: the signature table and the guard in front of a compiled kernel (test_aot_kernels loads
the installed extensions)."""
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
