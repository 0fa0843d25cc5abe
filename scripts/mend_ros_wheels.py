#!/usr/bin/env python3
"""Mend what the ROS 2 Jazzy PyPI wheels get wrong, inside a venv (no root needed).

Each message wheel's exported CMake target
(``<venv>/share/<pkg>/cmake/export_<pkg>__rosidl_generator_pyExport.cmake``) names the wheel
builder's ``/opt/python/cpXY-cpXY/include/pythonX.Y`` and its numpy include folder. CMake refuses
a target whose include directory does not exist, so building our message package against them
fails. This rewrites those paths in the venv's own copies to this interpreter's Python include
folder and this venv's numpy include folder. Idempotent; prints what it changed.

    python scripts/mend_ros_wheels.py [VENV_PREFIX]   (default: sys.prefix)
"""

from __future__ import annotations

import re
import sys
import sysconfig
from pathlib import Path

PY_INC = re.compile(r"/opt/python/cp\d+-cp\d+[^;\"\s]*?/include/python\d+\.\d+")
NP_INC = re.compile(r"/opt/python/cp\d+-cp\d+[^;\"\s]*?/site-packages/numpy/(?:_core|core)/include")


def main() -> int:
    prefix = Path(sys.argv[1] if len(sys.argv) > 1 else sys.prefix)
    py_inc = sysconfig.get_paths()["include"]
    if not Path(py_inc, "Python.h").exists():
        print(f"mend: no Python.h in {py_inc}: install the Python headers "
              f"(Debian/Ubuntu: sudo apt-get install python3-dev)", file=sys.stderr)
        return 1
    try:
        import numpy
    except ImportError:
        print("mend: numpy is not installed in this environment", file=sys.stderr)
        return 1
    np_inc = numpy.get_include()
    changed = 0
    for f in sorted((prefix / "share").glob("*/cmake/*.cmake")):
        text = f.read_text(encoding="utf-8", errors="surrogateescape")
        new = NP_INC.sub(np_inc, PY_INC.sub(py_inc, text))
        if new != text:
            f.write_text(new, encoding="utf-8", errors="surrogateescape")
            changed += 1
    print(f"mend: {changed} CMake export file(s) pointed at {py_inc} and {np_inc}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
