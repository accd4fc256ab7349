"""ament_python package of the stage cell (installed editable by `make`; built by colcon: scripts/colcon_build.sh)."""

import os
import sys
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "stage_cell"
HERE = Path(__file__).resolve().parent
# The cell's configuration (plants, scenarios, designs) lives at the top of the repository, beside this package
# (config/, DESIGN.md "Layout"); an installed package (colcon's install space) carries it in share/stage_cell/config.
CONFIG = HERE.parent.parent / "config"
CONFIG_FILES = [
    (f"share/{PACKAGE}/{folder.relative_to(CONFIG.parent).as_posix()}",
     sorted(os.path.relpath(f, HERE) for f in folder.iterdir() if f.is_file()))
    for folder in sorted({CONFIG, *(d for d in CONFIG.rglob("*") if d.is_dir())} if CONFIG.is_dir() else [])
    if any(f.is_file() for f in folder.iterdir())
]
# `setup.py install` is how colcon-ros builds an ament_python package (and how every ROS package is installed):
# its console scripts then go to lib/stage_cell, where `ros2 run stage_cell NAME` and launch_ros's
# Node(package="stage_cell", executable=NAME) look for them. pip (wheels, the Makefile's editable install) never
# runs `setup.py install` and keeps them in bin/. (A setup.cfg `[install] install_scripts` would move them for pip
# too: .venv/bin/stagecell would be gone.)
OPTIONS = {"install": {"install_scripts": f"$base/lib/{PACKAGE}"}} if "install" in sys.argv[1:] else {}

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={PACKAGE: ["launch/fastdds_discovery.xml"]},  # the cell's DDS profile (launch/domain.py)
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        *CONFIG_FILES,
    ],
    options=OPTIONS,
    install_requires=["setuptools"],
    zip_safe=False,  # Fast DDS reads the profile by its path
    description="Multirate precision-stage cell on ROS 2 Jazzy",
    license="Apache-2.0",
    python_requires=">=3.11",
    entry_points={
        "console_scripts": [
            "stagecell = stage_cell.cli:main",
            "stagecell-demo-talker = stage_cell.demo_exchange:talker_main",
            "stagecell-demo-listener = stage_cell.demo_exchange:listener_main",
            # the node host runs any nodes of any registered kind from a manifest (every layout); the
            # entries below are aliases, one per node module (a new kind names one of them, and
            # test_graph checks that every module the registry names is here)
            "stagecell-host = stage_cell.nodes.host:main",
            "plant_simulator = stage_cell.nodes.plant_simulator:main",
            "trajectory_generator = stage_cell.nodes.trajectory_generator:main",
            "ptc_feedforward = stage_cell.nodes.ptc_feedforward:main",
            "feedback = stage_cell.nodes.feedback:main",
            "synchronizer = stage_cell.nodes.synchronizer:main",
            "bag_recorder = stage_cell.nodes.bag_recorder:main",
            "live_view = stage_cell.nodes.live_view:main",
        ],
    },
)
