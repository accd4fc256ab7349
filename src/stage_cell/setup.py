"""ament_python package of the stage cell (installed editable by `make`)."""

from setuptools import find_packages, setup

PACKAGE = "stage_cell"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={PACKAGE: ["launch/fastdds_discovery.xml"]},  # the cell's DDS profile (launch/domain.py)
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
    ],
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
        ],
    },
)
