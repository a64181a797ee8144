"""The package's numba kernels (kinematics' solve3 and the ANNR law, which calls it), compiled ahead of time when
the build made them (coop_common.aot). One extension holds both modules, so the law never mixes a compiled
solve3 with a JIT caller."""
from coop_common.aot import Kernels

KERNELS = Kernels(__package__, ("kinematics", "annr_kernel"))
