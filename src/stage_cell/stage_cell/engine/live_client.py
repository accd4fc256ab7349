"""A client of the live view (:mod:`stage_cell.nodes.live_view`): the Foxglove WebSocket protocol, subscribe to all.

What Foxglove does when it opens the live view's URL, reduced to what a benchmark or a test needs: connect with
the ``foxglove.sdk.v1`` subprotocol, read the ``serverInfo`` and ``advertise`` messages (JSON text frames), subscribe
to every advertised channel and take the message data frames (binary: opcode 1, ``uint32`` subscription id,
``uint64`` log time in ns, the payload: here a JSON object) and the time frames (opcode 2, ``uint64`` ns).
"""

from __future__ import annotations

import json
import struct
import threading
import time
from dataclasses import dataclass, field
from typing import Any

#: The subprotocol of the Foxglove WebSocket protocol the SDK's server speaks.
SUBPROTOCOL = "foxglove.sdk.v1"
_MESSAGE_DATA = 0x01
_TIME = 0x02


@dataclass
class LiveSample:
    """One message of a channel: its topic, its log time (simulated, ns) and its fields."""

    topic: str
    log_time_ns: int
    values: dict[str, Any]


@dataclass
class LiveViewClient:
    """Subscribes to every channel of the live view at ``url`` and keeps what arrives (in a thread of its own).

    ``samples`` holds the messages in the order received; ``server_time_ns`` the latest time frame.
    """

    url: str
    connect_timeout_s: float = 30.0
    #: the CPUs its thread may run on (None: any), e.g. those the cell leaves to its other processes
    cpus: tuple[int, ...] | None = None
    samples: list[LiveSample] = field(default_factory=list)
    channels: dict[int, str] = field(default_factory=dict)
    server_time_ns: int = 0
    error: BaseException | None = None

    def __post_init__(self) -> None:
        self._subscribed = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="live-view-client", daemon=True)

    def start(self) -> LiveViewClient:
        self._thread.start()
        return self

    def wait_subscribed(self, timeout_s: float) -> bool:
        """Whether the client subscribed to the advertised channels within ``timeout_s``."""
        return self._subscribed.wait(timeout_s)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)

    def of(self, topic: str) -> list[LiveSample]:
        return [s for s in self.samples if s.topic == topic]

    def _connect(self) -> Any:
        from websockets.sync.client import connect

        deadline = time.monotonic() + self.connect_timeout_s
        while True:
            try:
                return connect(self.url, subprotocols=[SUBPROTOCOL], open_timeout=2.0)
            except OSError:  # the server is not up yet
                if time.monotonic() > deadline or self._stop.is_set():
                    raise
                time.sleep(0.02)

    def _run(self) -> None:
        from websockets.exceptions import ConnectionClosed

        if self.cpus:
            import os

            os.sched_setaffinity(threading.get_native_id(), self.cpus)
        try:
            with self._connect() as ws:
                subscriptions: dict[int, str] = {}
                while not self._stop.is_set():
                    try:
                        frame = ws.recv(timeout=0.2)
                    except TimeoutError:
                        continue
                    if isinstance(frame, str):
                        message = json.loads(frame)
                        if message.get("op") == "advertise":
                            wanted = []
                            for channel in message["channels"]:
                                sub_id = len(subscriptions) + 1
                                subscriptions[sub_id] = channel["topic"]
                                self.channels[channel["id"]] = channel["topic"]
                                wanted.append({"id": sub_id, "channelId": channel["id"]})
                            ws.send(json.dumps({"op": "subscribe", "subscriptions": wanted}))
                            self._subscribed.set()
                        continue
                    if frame[0] == _MESSAGE_DATA:
                        sub_id, log_time = struct.unpack_from("<IQ", frame, 1)
                        self.samples.append(LiveSample(subscriptions[sub_id], log_time, json.loads(frame[13:])))
                    elif frame[0] == _TIME:
                        (self.server_time_ns,) = struct.unpack_from("<Q", frame, 1)
        except ConnectionClosed:  # the server stopping at the end of a run: the normal way out
            pass
        except (OSError, ValueError, KeyError, struct.error) as exc:  # no server, or not the protocol
            self.error = exc
