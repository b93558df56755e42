"""call_idempotent: an unanswered service request is sent again until the timeout."""

from __future__ import annotations

from typing import Any

from tether_msgs_bridge.services import call_idempotent


class FakeFuture:
    def __init__(self, answered: bool) -> None:
        self.answered = answered

    def done(self) -> bool:
        return self.answered

    def result(self) -> str:
        return 'response'


class FakeClient:
    """Drops the responses to its first ``lost`` requests (the discovery race)."""

    def __init__(self, lost: int) -> None:
        self.lost = lost
        self.sent = 0
        self.removed: list[Any] = []

    def call_async(self, request: Any) -> FakeFuture:
        self.sent += 1
        return FakeFuture(self.sent > self.lost)

    def remove_pending_request(self, future: Any) -> None:
        self.removed.append(future)


def no_wait(cond: Any, seconds: float) -> bool:
    return bool(cond())


def test_a_dropped_response_is_asked_for_again() -> None:
    client = FakeClient(lost=2)
    assert call_idempotent(client, 'req', 10.0, no_wait, resend_s=0.0) == 'response'
    assert client.sent == 3 and len(client.removed) == 2


def test_no_answer_within_the_timeout_gives_none() -> None:
    client = FakeClient(lost=10**9)
    assert call_idempotent(client, 'req', 0.05, no_wait, resend_s=0.01) is None
    assert client.sent >= 1 and len(client.removed) == client.sent
