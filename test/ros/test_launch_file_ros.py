"""``stagecell launch-file`` against a real ``stagecell launch``: the same params files and host manifests.

``stagecell launch SCENARIO`` runs the scenario through ROS and leaves its ``params/`` (each node's
``ros__parameters``) and ``hosts/`` (each composed process's manifest) in its run folder; the generated launch
description, executed with stand-in ``launch``/``launch_ros`` modules (test/unit/test_launch_file.py; the real
ones are not installable here), writes its own into another run folder. Apart from the run folder in the paths,
they must be the same files.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "unit"))
from test_launch_file import _execute

from stage_cell.launch.launch_file import launch_file
from stage_cell.scenario import load_scenario

_RUN_DIR = re.compile(r"run folder (?P<dir>\S+)$", re.MULTILINE)


@pytest.mark.parametrize("layout", ["single", "per-plant"])
def test_the_launch_file_writes_the_params_and_manifests_a_real_launch_wrote(
    repo: Path, ros_env: dict[str, str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch, layout: str,
) -> None:
    scenario = "master_slave_ver4_disturbed"
    proc = subprocess.run([str(repo / ".venv/bin/stagecell"), "launch", scenario, "--layout", layout,
                           "--out", str(tmp_path / "runs")], capture_output=True, text=True, env=ros_env,
                          timeout=300, cwd=repo)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    launched = Path(_RUN_DIR.search(proc.stdout)["dir"]).resolve()
    generated = (tmp_path / "generated").resolve()
    generated.mkdir()
    _execute(launch_file(load_scenario(scenario), layout), generated, monkeypatch)
    for folder in ("params", "hosts"):
        want = sorted(p.name for p in (launched / folder).glob("*.yaml"))
        got = sorted(p.name for p in (generated / folder).glob("*.yaml"))
        assert got == want and want, (folder, got, want)
        for name in want:
            real = yaml.safe_load((launched / folder / name).read_text().replace(str(launched), "RUN_FOLDER"))
            ours = yaml.safe_load((generated / folder / name).read_text().replace(str(generated), "RUN_FOLDER"))
            assert ours == real, f"{folder}/{name} differs from what stagecell launch wrote"
