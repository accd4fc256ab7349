"""Intra-process delivery of a composed process: samples handed to the readers of the same process directly.

rclcpp's intra-process manager is the model: a publisher whose subscriptions all live in its
own process hands them the message without DDS; DDS carries it only when some subscription
lives elsewhere. Here (:class:`LocalBus`, one per composed process, :mod:`stage_cell.nodes.host`):

- every lockstep subscription of a hosted node (the ones a
  :class:`~stage_cell.nodes.common.LeanReceiver` takes from) gets a queue on the bus; its DDS
  subscription still exists, so the node, its topics and the publishers' matched counts are
  what every ROS tool saw before;
- a hosted SampleBlock publisher (:class:`BusPublisher`) compares, at each publish, its DDS
  matched count with the bus readers of its topic. While nobody else listens it appends a
  :class:`LocalSample` to each of their queues and does not touch DDS (no serialization, no
  take: measured by ``stagecell bench --engine ros --layout all``). Once a subscription outside
  the bus has matched (the recorder, a ``ros2 topic echo``, a node of another process, a
  callback subscription of this one), it publishes through DDS for the rest of the run and the
  bus readers take those messages from DDS as before. The switch is one-way, so a reader never
  sees a later sample before an earlier one (its queue is always emptied before DDS is asked).
- a message from a publisher outside the process (a rogue one included) reaches a bus reader
  through DDS as always, after what its queue holds, and meets the same checks.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from rclpy.publisher import Publisher
    from rclpy.subscription import Subscription


@dataclass(frozen=True)
class LocalSample:
    """What a lockstep reader uses of a SampleBlock, handed over inside the process (no copy of ``data``: the
    publishers assign a fresh array to every message they fill, never change one they published)."""

    tick: int
    period_ticks: int
    num_samples: int
    base_period_s: float
    channel_names: tuple[str, ...]
    data: Any  # array('d'), sample-major

    @classmethod
    def of(cls, msg: Any) -> LocalSample:
        return cls(msg.tick, msg.period_ticks, msg.num_samples, msg.base_period_s, tuple(msg.channel_names),
                   msg.data)


class LocalBus:
    """The bus readers of one process, by topic (see the module docstring)."""

    def __init__(self) -> None:
        self._readers: dict[str, list[deque]] = {}
        self._queues: dict[int, deque] = {}
        self.local_samples = 0  # handed over without DDS (a figure for the benchmark)

    def add_reader(self, subscription: Subscription) -> deque:
        """The queue of ``subscription`` (a lockstep subscription of a hosted node), created on first call."""
        queue = self._queues.get(id(subscription))
        if queue is None:
            queue = self._queues[id(subscription)] = deque()
            self._readers.setdefault(subscription.topic_name, []).append(queue)
        return queue

    def readers(self, topic: str) -> list[deque]:
        """The queues of the bus readers of ``topic`` (a live list: readers added later appear in it)."""
        return self._readers.setdefault(topic, [])


class BusPublisher:
    """A hosted node's SampleBlock publisher: to the bus while only bus readers listen, else to DDS."""

    def __init__(self, publisher: Publisher, bus: LocalBus) -> None:
        self._publisher = publisher
        self._bus = bus
        self._readers = bus.readers(publisher.topic_name)
        self.through_dds = False

    def __getattr__(self, name: str) -> Any:
        return getattr(self._publisher, name)

    def publish(self, msg: Any) -> None:
        if not self.through_dds and self._publisher.get_subscription_count() > len(self._readers):
            self.through_dds = True  # someone outside the bus listens: DDS from now on, for everyone
        if self.through_dds or not self._readers:
            self._publisher.publish(msg)
            return
        sample = LocalSample.of(msg)
        for queue in self._readers:
            queue.append(sample)
        self._bus.local_samples += 1
