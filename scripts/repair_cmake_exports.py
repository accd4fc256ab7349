"""Point the ROS wheels' exported CMake targets at this virtual environment.

The ``ros-jazzy-*`` wheels are built in a manylinux image, and their exported
``*Export.cmake`` files name that image's interpreter paths
(``/opt/python/cp311-cp311/include/python3.11`` and
``/opt/python/cp311-cp311/lib/python3.11/site-packages``). CMake refuses to
configure a package that depends on a target whose include directory does not
exist, so before building ``stage_interfaces`` those two prefixes are rewritten
to this interpreter's include directory and this venv's site-packages.

Idempotent: a file that no longer names the foreign prefixes is left alone.
Prints the number of files rewritten.
"""

from __future__ import annotations

import sys
import sysconfig
from pathlib import Path

FOREIGN_INCLUDE = "/opt/python/cp311-cp311/include/python3.11"
FOREIGN_SITE_PACKAGES = "/opt/python/cp311-cp311/lib/python3.11/site-packages"


def repair(prefix: Path) -> int:
    """Rewrite the foreign prefixes in every ``*.cmake`` file under ``prefix/share``."""
    include_dir = sysconfig.get_paths()["include"]
    site_packages = sysconfig.get_paths()["purelib"]
    if not Path(include_dir, "Python.h").exists():
        raise SystemExit(
            f"error: Python.h not found in {include_dir}; "
            "install the Python 3.11 headers: apt-get install -y python3.11-dev"
        )
    rewritten = 0
    for path in sorted((prefix / "share").glob("*/cmake/*.cmake")):
        text = path.read_text()
        if "/opt/python/cp311-cp311" not in text:
            continue
        new = text.replace(FOREIGN_INCLUDE, include_dir).replace(
            FOREIGN_SITE_PACKAGES, site_packages
        )
        if new != text:
            path.write_text(new)
            rewritten += 1
    return rewritten


if __name__ == "__main__":
    count = repair(Path(sys.prefix))
    print(f"repair_cmake_exports: rewrote {count} file(s) under {sys.prefix}/share")
