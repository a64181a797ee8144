"""The package's numba kernels (dynamics), compiled ahead of time when the build made them (coop_common.aot)."""
from coop_common.aot import Kernels

KERNELS = Kernels(__package__, ("dynamics",))
