"""Shared fixtures: the repository root, the venv interpreter, an isolated ROS env."""

from __future__ import annotations

import itertools
import os
import signal
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
_domain_offsets = itertools.count()
# The run's domain (scripts/run_tests.sh) places the tests' domains in 11 .. 99: 1 .. 10 are left to the cells
# that lease the first free domains themselves (test_isolation.py, in a lock folder of its own), and 100, 101 to
# a two-cell sweep whose workers take the two domains after its own (sweep.runner.worker_domain). Under
# pytest-xdist each worker has a range of its own there; the last domain of the range is the worker's own, for
# the tests that start ROS processes in the environment's domain, and the one before it is kept free for a
# test that uses the domain after its own (a two-cell sweep).
_LEASED = 10
_POOL = 99 - _LEASED
_BASE_DOMAIN = int(os.environ.get("ROS_DOMAIN_ID", "42"))
_WORKER = int(os.environ.get("PYTEST_XDIST_WORKER", "gw0")[2:] or 0)
_SPAN = _POOL // int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))


def _domain(offset: int) -> int:
    """The ``offset``-th domain of this worker's range."""
    return _LEASED + 1 + (_BASE_DOMAIN + _WORKER * _SPAN + offset) % _POOL


if "PYTEST_XDIST_WORKER" in os.environ:
    os.environ["ROS_DOMAIN_ID"] = str(_domain(_SPAN - 1))

# A suite started as a background job of a non-interactive shell (`make test &` in a script) inherits
# SIGINT ignored, and so would every launcher it starts; the tests that stop a cell with Ctrl-C need
# SIGINT delivered. A handler (unlike SIG_IGN) is not inherited across exec: the children get the default.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


@pytest.fixture(scope="session")
def repo() -> Path:
    return REPO


@pytest.fixture
def ros_env() -> dict[str, str]:
    """Environment for child processes with a ROS graph of their own.

    Every test that starts ROS processes gets its own ``ROS_DOMAIN_ID`` (derived
    from the run's domain, set by ``scripts/run_tests.sh``) and localhost-only
    discovery, so a process left over from one test can never answer another.
    """
    return isolated_ros_env()


def isolated_ros_env() -> dict[str, str]:
    """What :func:`ros_env` gives, for a fixture of a wider scope (each call: the next domain).

    Each worker cycles through its own range of domains (above), so two workers never share one, and no test's
    domain is one that a leasing cell takes.
    """
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(_domain(next(_domain_offsets) % (_SPAN - 2)))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    return env


@pytest.fixture(scope="session")
def python() -> str:
    return sys.executable
