"""Deduplicator: each sample once, whichever of two subscriptions delivers it first."""

from __future__ import annotations

from tether_msgs_bridge.dedupe import Deduplicator, sample_key


def info(ts: int, seq: int) -> dict[str, int]:
    return {'source_timestamp': ts, 'publication_sequence_number': seq}


def test_a_sample_passes_once_and_distinct_samples_all_pass() -> None:
    d = Deduplicator()
    assert d.first(info(10, 1), b'a')
    assert not d.first(info(10, 1), b'a')  # the same sample from the other subscription
    assert d.first(info(10, 2), b'a')  # the same text sent again: a new sample
    assert d.first(info(10, 1), b'b')  # another publisher, same stamp and number
    assert d.first(info(11, 1), b'a')
    assert d.duplicates == 1


def test_without_message_info_nothing_is_dropped() -> None:
    d = Deduplicator()
    assert sample_key(None, b'a') is None and sample_key({}, b'a') is None
    assert d.first(None, b'a') and d.first(None, b'a')
    assert d.first({'source_timestamp': 0, 'publication_sequence_number': 0}, 'x')
    assert d.first({'source_timestamp': 0, 'publication_sequence_number': 0}, 'x')


def test_the_window_is_bounded() -> None:
    d = Deduplicator(window=3)
    for seq in range(1, 6):
        assert d.first(info(1, seq), 'x')
    assert len(d._seen) == 3
    assert not d.first(info(1, 5), 'x')  # recent: remembered
    assert d.first(info(1, 1), 'x')  # forgotten beyond the window


def test_history_is_what_was_sent_before_a_nodes_start() -> None:
    from tether_msgs_bridge.dedupe import sent_before, source_time_ns

    assert source_time_ns(info(10, 1)) == 10 and source_time_ns(None) == 0
    assert sent_before(info(9, 1), 10) and not sent_before(info(10, 1), 10)
    assert sent_before(None, 10)  # no timestamp: counted as history
