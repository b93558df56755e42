"""Each message once, when two subscriptions on one topic can both deliver it.

DDS gives no single subscription that both matches every publisher and receives what a
transient-local publisher sent before the match: a volatile reader matches volatile and
transient-local writers but drops what a writer sent before the reader knew it (under load
that window lasts seconds, and a command published in it is lost); a transient-local
reader receives that history but refuses volatile writers (``ros2 topic pub``). So nodes
that must miss nothing subscribe twice, volatile and transient-local (or reliable and best
effort), and pass each sample through :class:`Deduplicator`: a sample both deliver has the
same source timestamp, publication sequence number and bytes.
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Any

__all__ = ['Deduplicator', 'sample_key', 'sent_before', 'source_time_ns']

#: Samples remembered per topic: far more than two subscriptions' queues can hold apart.
WINDOW = 4096


def source_time_ns(info: dict[str, Any] | None) -> int:
    """The sample's source timestamp [ns, the publisher's wall clock]; 0 when the
    middleware gave none."""
    return int((info or {}).get('source_timestamp') or 0)


def sent_before(info: dict[str, Any] | None, t_ns: int) -> bool:
    """Whether a sample was sent before ``t_ns`` (``time.time_ns()`` of a node's start):
    history a transient-local subscription receives from a publisher, not meant for this
    node. Exact on one host or with synchronised clocks; a sample without a timestamp
    counts as history."""
    return source_time_ns(info) < t_ns


def sample_key(info: dict[str, Any] | None, data: Any) -> tuple[int, int, int] | None:
    """What identifies a sample: (source timestamp [ns], publication sequence number,
    hash of the payload); ``None`` when the middleware gave neither number (then no key is
    safe). ``data`` is the payload (bytes of a raw subscription, or a message field)."""
    if not info:
        return None
    ts = source_time_ns(info)
    seq = int(info.get('publication_sequence_number') or 0)
    if ts <= 0 and seq <= 0:
        return None
    return ts, seq, hash(data)


class Deduplicator:
    """Remembers the last :data:`WINDOW` samples' keys; :meth:`first` is true once per key.

    A sample without a key (no message info) always passes: duplicates are then possible,
    losses are not. Not thread-safe: both subscriptions must be served by one thread (a
    SingleThreadedExecutor, or one mutually exclusive callback group), as the nodes are.
    """

    def __init__(self, window: int = WINDOW) -> None:
        self.window = int(window)
        self._seen: OrderedDict[tuple[int, int, int], None] = OrderedDict()
        self.duplicates = 0

    def first(self, info: dict[str, Any] | None, data: Any) -> bool:
        key = sample_key(info, data)
        if key is None:
            return True
        if key in self._seen:
            self.duplicates += 1
            return False
        self._seen[key] = None
        if len(self._seen) > self.window:
            self._seen.popitem(last=False)
        return True
