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
  bus readers take those messages from DDS as before. The switch is one-way, and after it a
  reader empties its queue before it asks DDS, so it never sees a later sample before an earlier one.
- a message from a publisher outside the process (a rogue one included) reaches a bus reader
  through DDS as always and meets the same checks: while the topic's samples go over the bus, a
  reader asks DDS first (all it can hold then is such a message; an empty take costs about 1 us).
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


@dataclass
class BusTopic:
    """One topic on the bus: the queues of its bus readers and whether its publisher went over to DDS."""

    readers: list[deque]
    through_dds: bool = False


@dataclass
class BusReader:
    """A bus reader's view: its queue and its topic."""

    queue: deque
    topic: BusTopic


class LocalBus:
    """The bus readers of one process, by topic (see the module docstring)."""

    def __init__(self) -> None:
        self._topics: dict[str, BusTopic] = {}
        self._readers: dict[int, BusReader] = {}
        self.local_samples = 0  # handed over without DDS (a figure for the benchmark)

    def topic(self, name: str) -> BusTopic:
        """The bus's record of topic ``name`` (created on first use; readers added later appear in it)."""
        return self._topics.setdefault(name, BusTopic([]))

    def add_reader(self, subscription: Subscription) -> BusReader:
        """``subscription`` (a lockstep subscription of a hosted node) as a bus reader, created on first call."""
        reader = self._readers.get(id(subscription))
        if reader is None:
            topic = self.topic(subscription.topic_name)
            reader = self._readers[id(subscription)] = BusReader(deque(), topic)
            topic.readers.append(reader.queue)
        return reader


class BusPublisher:
    """A hosted node's SampleBlock publisher: to the bus while only bus readers listen, else to DDS."""

    def __init__(self, publisher: Publisher, bus: LocalBus) -> None:
        self._publisher = publisher
        self._bus = bus
        self._topic = bus.topic(publisher.topic_name)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._publisher, name)

    def publish(self, msg: Any) -> None:
        topic = self._topic
        if not topic.through_dds and self._publisher.get_subscription_count() > len(topic.readers):
            topic.through_dds = True  # someone outside the bus listens: DDS from now on, for everyone
        if topic.through_dds or not topic.readers:
            self._publisher.publish(msg)
            return
        sample = LocalSample.of(msg)
        for queue in topic.readers:
            queue.append(sample)
        self._bus.local_samples += 1
