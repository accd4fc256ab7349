#!/usr/bin/env bash
# Stop at once, naming what is missing and the apt-get line that provides it,
# when a prerequisite the Makefile cannot install itself is absent.
set -u
PYTHON="${1:-python3}"
missing=0
need() {  # need WHAT APT_PACKAGES
    echo "error: $1 is missing; install it with: apt-get update && apt-get install -y $2" >&2
    missing=1
}
command -v cmake >/dev/null 2>&1 || need "cmake" "cmake"
command -v cc >/dev/null 2>&1 || command -v gcc >/dev/null 2>&1 || need "a C compiler (cc/gcc)" "gcc"
command -v c++ >/dev/null 2>&1 || command -v g++ >/dev/null 2>&1 || need "a C++ compiler (c++/g++)" "g++"
command -v make >/dev/null 2>&1 || need "make" "make"
if ! command -v "$PYTHON" >/dev/null 2>&1; then
    need "$PYTHON (CPython 3.11)" "python3.11 python3.11-venv python3.11-dev"
else
    version="$("$PYTHON" -c 'import sys; print("%d.%d" % sys.version_info[:2])')"
    if [ "$version" != "3.11" ]; then
        echo "error: $PYTHON is Python $version, but the ROS 2 Jazzy wheels need CPython 3.11;" \
             "install it (apt-get install -y python3.11 python3.11-venv python3.11-dev) and run" \
             "make PYTHON=python3.11" >&2
        missing=1
    else
        include="$("$PYTHON" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')"
        [ -f "$include/Python.h" ] || need "the Python 3.11 headers ($include/Python.h)" "python3.11-dev"
        "$PYTHON" -c 'import venv, ensurepip' >/dev/null 2>&1 || need "the Python venv module" "python3.11-venv"
    fi
fi
exit $missing
