"""A DDS domain of its own for every cell, found by lock files (no ROS import).

Two cells in one domain hear each other: the second cell's feedback takes the first one's
measurement, and anyone on the subnet can send moves to a live cell. So unless the user sets
``ROS_DOMAIN_ID`` explicitly, each cell leases a free domain ID for as long as its launcher
runs: the first ID in 1 .. 101 whose lock file (``<runtime dir>/stagecell-domains/<id>.lock``)
it can ``flock`` exclusively. The lock goes with the process (a crashed launcher frees its
ID at once, nothing to clean up), and the file says which scenario, run folder and pid hold
it, which is how ``stagecell move`` finds the running cells. IDs above 101 would collide with
the ephemeral ports on Linux (the RTPS port formula); 0 is every other ROS user's default and
is never taken.

Discovery is localhost-only (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``) unless the user asks
for the subnet (``--network``, or their own ``ROS_AUTOMATIC_DISCOVERY_RANGE``), and quick: the cell's
Fast DDS profile (:data:`DISCOVERY_PROFILE`) announces every participant five times a second, unless the
user names a profile file of their own.
"""

from __future__ import annotations

import fcntl
import json
import os
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

#: Domain IDs a cell may lease (Linux: 0 .. 101 map to unused ports; 0 is the default everyone shares).
DOMAINS = range(1, 102)
#: The cell's Fast DDS participant profile: announcements every 0.2 s, not 3 s (see the file).
DISCOVERY_PROFILE = Path(__file__).with_name("fastdds_discovery.xml")
#: Where Fast DDS looks for a profile file (the older name first; Fast DDS 2.14 reads both).
PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")


def lock_dir() -> Path:
    """Where the leases are: ``$XDG_RUNTIME_DIR/stagecell-domains``, else the temporary directory's."""
    base = os.environ.get("STAGECELL_DOMAIN_DIR") or os.environ.get("XDG_RUNTIME_DIR") or tempfile.gettempdir()
    return Path(base) / "stagecell-domains"


@dataclass
class DomainLease:
    """The domain a cell runs in; :meth:`apply` puts it into this process's environment (children inherit)."""

    domain: int
    explicit: bool  # the user's ROS_DOMAIN_ID: no lease, no lock file
    discovery: str  # LOCALHOST or SUBNET (or what the user set)
    _fd: int | None = field(default=None, repr=False)
    path: Path | None = None
    _saved: dict[str, str | None] = field(default_factory=dict, repr=False)

    def apply(self) -> None:
        """Set ``ROS_DOMAIN_ID``, the discovery range and (unless the user named one) the Fast DDS profile here,
        before this process's rclpy starts; :meth:`release` puts back what was there."""
        settings = [("ROS_DOMAIN_ID", str(self.domain)), ("ROS_AUTOMATIC_DISCOVERY_RANGE", self.discovery)]
        if not any(os.environ.get(name) for name in PROFILE_VARIABLES):
            settings.append((PROFILE_VARIABLES[0], str(DISCOVERY_PROFILE)))
        for name, value in settings:
            self._saved.setdefault(name, os.environ.get(name))
            os.environ[name] = value

    @property
    def exposed(self) -> bool:
        return self.discovery.upper() != "LOCALHOST"

    def describe(self) -> str:
        """One line: where the cell runs and who can reach it."""
        where = "the user's ROS_DOMAIN_ID" if self.explicit else "leased"
        if self.exposed:
            return (f"ROS domain {self.domain} ({where}), discovery {self.discovery}: the cell is reachable from "
                    "the network (DDS traffic is neither authenticated nor encrypted)")
        return f"ROS domain {self.domain} ({where}), localhost only"

    def release(self) -> None:
        for name, value in self._saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value
        self._saved.clear()
        if self._fd is not None:
            os.close(self._fd)  # the flock goes with the descriptor
            self._fd = None

    def __enter__(self) -> DomainLease:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.release()


def lease_domain(scenario: str, run_dir: Path | str, network: bool = False) -> DomainLease:
    """The domain for a cell: the user's ``ROS_DOMAIN_ID``, else the first free one of :data:`DOMAINS`.

    ``network``: discovery on the subnet; without it, localhost only unless the user set
    ``ROS_AUTOMATIC_DISCOVERY_RANGE`` themselves. Raises ``RuntimeError`` when every ID is leased.
    """
    user_range = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "")
    discovery = "SUBNET" if network else (user_range or "LOCALHOST")
    explicit = os.environ.get("ROS_DOMAIN_ID", "").strip()
    if explicit:
        return DomainLease(int(explicit), True, discovery)
    directory = lock_dir()
    directory.mkdir(parents=True, exist_ok=True)
    for domain in DOMAINS:
        path = directory / f"{domain}.lock"
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        record = {"domain": domain, "scenario": scenario, "run_dir": str(run_dir), "pid": os.getpid(),
                  "discovery": discovery, "started": time.time()}
        os.ftruncate(fd, 0)
        os.write(fd, json.dumps(record).encode())
        return DomainLease(domain, False, discovery, fd, path)
    raise RuntimeError(f"every ROS domain {DOMAINS.start} .. {DOMAINS.stop - 1} is leased by a running cell "
                       f"(lock files in {directory}); stop one or set ROS_DOMAIN_ID")


def running_cells() -> list[dict[str, Any]]:
    """The cells that hold a lease now (scenario, domain, run folder, pid), by domain."""
    directory = lock_dir()
    cells = []
    for path in sorted(directory.glob("*.lock"), key=lambda p: int(p.stem) if p.stem.isdigit() else -1):
        try:
            fd = os.open(path, os.O_RDONLY)
        except OSError:
            continue
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
            except OSError:  # held: a cell runs
                try:
                    cells.append(json.loads(path.read_text()))
                except (OSError, ValueError):
                    continue
            else:
                fcntl.flock(fd, fcntl.LOCK_UN)
        finally:
            os.close(fd)
    return cells
