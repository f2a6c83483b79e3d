"""Rewrite build-machine paths in the CMake export files of the ROS 2 wheels.

Why: the PyPI wheels of the Jazzy message packages were built in a manylinux
container whose Python lived in /opt/python/cp311-cp311. Their
share/*/cmake/*Export.cmake files name that Python's include dir and its numpy
include dir; CMake's generate step then fails with "includes non-existent
path" when colcon builds an interface package (intuphys_msgs) against them.
Pointing those paths at this venv's Python include dir and numpy include dir
fixes the build. The rewrite is idempotent: once no file names the old paths,
it does nothing.
"""
import pathlib
import sys
import sysconfig

import numpy

OLD_INCLUDE = "/opt/python/cp311-cp311/include/python3.11"
OLD_NUMPY = "/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include"


def main(prefix: str) -> int:
    new_include = sysconfig.get_paths()["include"]
    new_numpy = numpy.get_include()
    changed = 0
    for path in pathlib.Path(prefix, "share").glob("*/cmake/*.cmake"):
        text = path.read_text()
        if OLD_INCLUDE not in text and OLD_NUMPY not in text:
            continue
        # numpy first: OLD_INCLUDE is not a prefix of it, but keep the order explicit.
        text = text.replace(OLD_NUMPY, new_numpy).replace(OLD_INCLUDE, new_include)
        path.write_text(text)
        changed += 1
    print(f"fix_cmake_paths: rewrote {changed} CMake export file(s) under {prefix}/share")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else sys.prefix))
