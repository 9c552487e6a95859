"""Point the ROS wheels' CMake exports at this venv's Python.

The ros-jazzy-* wheels were built in a manylinux image; their generated
``export_*__rosidl_generator_pyExport.cmake`` files name ``/opt/python/cp3XX-cp3XX/...`` include
directories (Python.h, numpy headers) that do not exist here, so building any interface package
(causeway_msgs) fails. Rewrite them to this interpreter's include dirs. Idempotent.
"""

from __future__ import annotations

import re
import sys
import sysconfig
from pathlib import Path

import numpy

PREFIX = Path(sys.prefix)
PY_INCLUDE = sysconfig.get_paths()["include"]
SITE = sysconfig.get_paths()["purelib"]
PATTERN = re.compile(r"/opt/python/cp3\d+-cp3\d+/(include/python3\.\d+|lib/python3\.\d+/site-packages)")


def _replacement(match: re.Match[str]) -> str:
    return PY_INCLUDE if match.group(1).startswith("include") else SITE


def main() -> int:
    changed = 0
    for root in (PREFIX / "share", Path(SITE)):
        for path in root.rglob("*.cmake"):
            text = path.read_text(errors="replace")
            if "/opt/python/" not in text:
                continue
            new = PATTERN.sub(_replacement, text)
            if new != text:
                path.write_text(new)
                changed += 1
    left = [p for p in (PREFIX / "share").rglob("*.cmake") if "/opt/python/" in p.read_text(errors="replace")]
    print(f"fix_ros_wheel_cmake: rewrote {changed} files (numpy include {numpy.get_include()})")
    if left:
        print(f"fix_ros_wheel_cmake: still /opt/python in {left[:3]}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
