"""The Makefile's set-up logic: stamps, interface rebuild, prerequisite checks."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

IFACE_STAMP = ".venv/.stamp-interfaces"


def _make(repo: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        ["make", "--no-print-directory", *args], cwd=repo, capture_output=True, text=True, timeout=900
    )


def test_setup_is_current_after_make(repo: Path) -> None:
    """`make test` has just run its set-up: nothing is out of date, nothing is redone."""
    assert _make(repo, "-q", "setup").returncode == 0
    result = _make(repo, "setup")
    assert result.returncode == 0, result.stderr
    assert "building stage_interfaces" not in result.stdout
    assert "creating .venv" not in result.stdout
    assert "installing" not in result.stdout


def _copy_for_setup(repo: Path, copy: Path) -> None:
    """What `make setup` reads, copied with its times, and a venv of links to the real one with its own stamps.

    The copy's interface build reads the real venv (ament, rosidl) through the links and installs
    into a prefix of its own (``IFACE_PREFIX``): neither the tested tree nor its venv changes.
    """
    for name in ("Makefile", "requirements.txt", "requirements-dev.txt"):
        shutil.copy2(repo / name, copy / name)
    for folder in ("scripts", "stage_interfaces"):
        shutil.copytree(repo / folder, copy / folder)
    (copy / "src" / "stage_cell").mkdir(parents=True)
    for name in ("setup.py", "package.xml"):
        shutil.copy2(repo / "src" / "stage_cell" / name, copy / "src" / "stage_cell" / name)
    (copy / "build").mkdir()
    venv = copy / ".venv"
    venv.mkdir()
    for entry in (repo / ".venv").iterdir():
        if entry.name.startswith(".stamp-"):
            shutil.copy2(entry, venv / entry.name)
        else:
            (venv / entry.name).symlink_to(entry)


def test_touching_a_msg_rebuilds_the_interfaces(repo: Path, tmp_path: Path) -> None:
    """On a copy of the tree: a touched .msg makes the interfaces stale and `make setup` rebuilds only them."""
    copy = tmp_path / "tree"
    copy.mkdir()
    _copy_for_setup(repo, copy)
    prefix = tmp_path / "prefix"
    variables = (f"IFACE_PREFIX={prefix}",)
    assert _make(copy, "-q", "setup", *variables).returncode == 0, "the copy must start up to date"
    msg = copy / "stage_interfaces" / "msg" / "SampleBlock.msg"
    stamp = copy / IFACE_STAMP
    before = stamp.stat().st_mtime
    now = time.time()
    os.utime(msg, (now, now))
    assert _make(copy, "-q", IFACE_STAMP, *variables).returncode == 1, "a touched .msg must make the interfaces stale"
    result = _make(copy, "setup", *variables)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "setup: building stage_interfaces" in result.stdout
    assert "creating .venv" not in result.stdout, "touching a .msg must not recreate the venv"
    assert "installing src/stage_cell" not in result.stdout
    assert stamp.stat().st_mtime > before
    assert list(prefix.rglob("SampleBlock.msg")), "the rebuilt interfaces went to the copy's prefix"
    # And after the rebuild, touching nothing rebuilds nothing.
    again = _make(copy, "setup", *variables)
    assert again.returncode == 0
    assert "building stage_interfaces" not in again.stdout
    # The tested tree was not touched.
    assert (repo / "stage_interfaces" / "msg" / "SampleBlock.msg").stat().st_mtime < now
    assert _make(repo, "-q", "setup").returncode == 0


def test_missing_cmake_is_named_with_its_apt_line(repo: Path, tmp_path: Path) -> None:
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    # The real interpreter behind the venv (pyenv's shim would need pyenv on PATH).
    (bin_dir / "python3").symlink_to(os.path.realpath(sys.executable))
    for tool in ("cc", "c++", "make"):
        found = shutil.which(tool)
        if found:
            (bin_dir / tool).symlink_to(found)
    result = subprocess.run(
        [shutil.which("bash") or "/bin/bash", str(repo / "scripts" / "check_prereqs.sh"), "python3"],
        env={"PATH": str(bin_dir)}, capture_output=True, text=True, timeout=60,
    )
    assert result.returncode == 1
    assert "cmake is missing" in result.stderr
    assert "apt-get install -y cmake" in result.stderr


def test_prerequisites_present_here(repo: Path) -> None:
    result = subprocess.run(
        ["bash", str(repo / "scripts" / "check_prereqs.sh"), "python3"],
        capture_output=True, text=True, timeout=60,
    )
    if result.returncode != 0:
        pytest.fail(result.stderr)
