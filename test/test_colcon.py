"""Both packages build in a colcon workspace (scripts/colcon_build.sh), and the cell runs from its install space.

One build for the whole module (about 35 s of CPU): a copy of the tree as a user's workspace holds it, a clone in
``ws/src/stage-cell`` (stage_interfaces/, src/stage_cell/ and the config/ that setup.py installs into
share/stage_cell/config), with no build products and no venv in it.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

BUILD_TIMEOUT_S = 600


def _copy_tree(repo: Path, clone: Path) -> None:
    """What a clone holds of the two packages and their configuration (no egg-info, caches or build products)."""
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info", "*.pyc")
    shutil.copytree(repo / "stage_interfaces", clone / "stage_interfaces", ignore=ignore)
    shutil.copytree(repo / "src" / "stage_cell", clone / "src" / "stage_cell", ignore=ignore)
    shutil.copytree(repo / "config", clone / "config", ignore=ignore)


@pytest.fixture(scope="module")
def workspace(repo: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    ws = tmp_path_factory.mktemp("colcon") / "ws"
    _copy_tree(repo, ws / "src" / "stage-cell")
    result = subprocess.run([str(repo / "scripts" / "colcon_build.sh"), str(ws)], capture_output=True, text=True,
                            timeout=BUILD_TIMEOUT_S)
    if result.returncode != 0:
        logs = sorted((ws / "log").glob("latest_build/*/stdout_stderr.log"))
        tails = "\n".join(f"--- {p.parent.name}\n" + "\n".join(p.read_text().splitlines()[-30:]) for p in logs)
        pytest.fail(f"colcon build failed ({result.returncode}):\n{result.stdout[-3000:]}\n{result.stderr[-3000:]}\n"
                    f"{tails}")
    return ws


def _in_install_space(repo: Path, ws: Path, command: str, env: dict[str, str], cwd: Path) -> str:
    """Run ``command`` in bash after sourcing the install space's setup.sh (the venv's bin/ first on PATH)."""
    script = f'export PATH="{repo / ".venv" / "bin"}:$PATH"; . "{ws / "install" / "setup.sh"}"; {command}'
    env = {k: v for k, v in env.items() if k not in ("PYTHONPATH", "AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH")}
    result = subprocess.run(["bash", "-c", script], capture_output=True, text=True, env=env, cwd=cwd, timeout=300)
    assert result.returncode == 0, f"{command}\nstdout:\n{result.stdout[-3000:]}\nstderr:\n{result.stderr[-4000:]}"
    return result.stdout


def test_install_space_layout(workspace: Path) -> None:
    install = workspace / "install"
    site = install / "stage_cell" / "lib" / "python3.11" / "site-packages" / "stage_cell"
    assert (site / "cli" / "launch_file.py").is_file() and (site / "launch" / "fastdds_discovery.xml").is_file()
    # the console scripts where `ros2 run` and launch_ros's Node(package=..., executable=...) look for them
    scripts = install / "stage_cell" / "lib" / "stage_cell"
    for name in ("stagecell", "stagecell-host", "plant_simulator", "bag_recorder"):
        assert os.access(scripts / name, os.X_OK), name
    share = install / "stage_cell" / "share"
    assert (share / "ament_index" / "resource_index" / "packages" / "stage_cell").is_file()
    assert (share / "stage_cell" / "package.xml").is_file()
    assert (share / "stage_cell" / "config" / "scenarios" / "gantry_multirate_vsptc.yaml").is_file()
    assert list((install / "stage_interfaces").rglob("libstage_interfaces__rosidl_typesupport_fastrtps_c.so"))
    assert (install / "stage_interfaces" / "share" / "stage_interfaces" / "msg" / "SampleBlock.msg").is_file()


def test_scenario_runs_through_ros_from_the_install_space(repo: Path, workspace: Path, tmp_path: Path) -> None:
    from conftest import isolated_ros_env

    env = isolated_ros_env()
    install = workspace / "install"
    where = json.loads(_in_install_space(repo, workspace, (
        "python -c 'import json, stage_cell, stage_cell.config as c, stage_interfaces.msg as m; "
        "print(json.dumps([stage_cell.__file__, str(c.CONFIG_DIR), m.__file__]))'"), env, tmp_path).splitlines()[-1])
    package, config_dir, messages = (Path(p) for p in where)
    assert package.is_relative_to(install / "stage_cell"), package
    assert messages.is_relative_to(install / "stage_interfaces"), messages
    assert (config_dir / "scenarios").is_dir(), (
        f"the installed stage_cell looks for its configuration in {config_dir}: stage_cell.config needs to fall "
        "back to the installed share/stage_cell/config (<prefix>/share/stage_cell/config beside its site-packages)")
    stagecell = install / "stage_cell" / "lib" / "stage_cell" / "stagecell"
    out = _in_install_space(repo, workspace, (
        f'"{stagecell}" run gantry_multirate_vsptc --engine ros --json --out "{tmp_path / "runs"}"'), env, tmp_path)
    summary = json.loads(out.strip().splitlines()[-1])
    assert summary["engine"] == "ros"
    assert summary["metrics"] and "X2" in summary["metrics"]
    bag = Path(summary["bag"])
    assert bag.is_relative_to(tmp_path) and (bag / "metadata.yaml").is_file() and list(bag.glob("*.mcap"))
