#!/usr/bin/env python3
"""Rewrite the build-machine include paths baked into the ROS 2 wheels' CMake exports.

The PyPI wheels of ROS 2 Jazzy ship ``share/*/cmake/*Export.cmake`` files whose
``INTERFACE_INCLUDE_DIRECTORIES`` name the machine that built them
(``/opt/python/cp311-cp311/...``).  CMake refuses imported targets with
non-existent include paths, so ``rosidl_generate_interfaces`` fails.  This
script replaces those two prefixes with this interpreter's include directory and
numpy's include directory.  It is idempotent: a second run changes nothing.
"""
import pathlib
import sys
import sysconfig

import numpy

BUILD_PY_INCLUDE = "/opt/python/cp311-cp311/include/python3.11"
BUILD_NP_INCLUDE = "/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include"


def main(prefix: str) -> int:
    py_inc = sysconfig.get_paths()["include"]
    np_inc = numpy.get_include()
    changed = 0
    for f in pathlib.Path(prefix, "share").glob("*/cmake/*Export*.cmake"):
        text = f.read_text()
        new = text.replace(BUILD_NP_INCLUDE, np_inc).replace(BUILD_PY_INCLUDE, py_inc)
        if new != text:
            f.write_text(new)
            changed += 1
    print(f"fix_cmake_exports: {changed} file(s) rewritten under {prefix}/share "
          f"(python include {py_inc}, numpy include {np_inc})")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else sys.prefix))
