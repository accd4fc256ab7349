"""The DDS environment of a cell (stage_cell.launch.domain): its domain, the discovery range and the Fast DDS
profile, put into the process's environment before its rclpy starts and taken back after. That Fast DDS reads
the profile: test/ros/test_isolation.py."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from stage_cell.launch.domain import DISCOVERY_PROFILE, PROFILE_VARIABLES, lease_domain

FAST_DDS = "{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}"


@pytest.fixture
def clean_env(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> pytest.MonkeyPatch:
    for name in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", *PROFILE_VARIABLES):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("STAGECELL_DOMAIN_DIR", str(tmp_path / "domains"))
    return monkeypatch


def test_apply_sets_the_domain_the_range_and_the_cells_profile_and_release_puts_back(
    clean_env: pytest.MonkeyPatch, tmp_path: Path,
) -> None:
    import os

    with lease_domain("a scenario", tmp_path) as lease:
        lease.apply()
        assert os.environ["ROS_DOMAIN_ID"] == str(lease.domain)
        assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
        assert os.environ[PROFILE_VARIABLES[0]] == str(DISCOVERY_PROFILE)
        assert PROFILE_VARIABLES[1] not in os.environ
    for name in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", *PROFILE_VARIABLES):
        assert name not in os.environ, name


@pytest.mark.parametrize("variable", PROFILE_VARIABLES)
def test_a_users_own_profile_file_wins(clean_env: pytest.MonkeyPatch, tmp_path: Path, variable: str) -> None:
    import os

    clean_env.setenv(variable, "/the/users/profiles.xml")
    with lease_domain("a scenario", tmp_path) as lease:
        lease.apply()
        assert os.environ[variable] == "/the/users/profiles.xml"
        assert all(os.environ.get(name) in (None, "/the/users/profiles.xml") for name in PROFILE_VARIABLES)
    assert os.environ[variable] == "/the/users/profiles.xml"


def test_the_profile_is_fast_dds_defaults_but_a_0_2_s_announcement_period() -> None:
    root = ET.parse(DISCOVERY_PROFILE).getroot()
    (participant,) = root.findall(f"{FAST_DDS}participant")
    assert participant.get("is_default_profile") == "true"
    leaves = [element for element in participant.iter() if len(element) == 0]
    assert [leaf.tag.removeprefix(FAST_DDS) for leaf in leaves] == ["sec", "nanosec"]
    (period,) = participant.iter(f"{FAST_DDS}leaseAnnouncement")
    assert int(period.findtext(f"{FAST_DDS}sec")) + int(period.findtext(f"{FAST_DDS}nanosec")) * 1e-9 == 0.2

