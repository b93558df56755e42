"""Service calls that survive ROS 2's client/service discovery race.

A client's ``service_is_ready()`` (and ``wait_for_service``) can be true while the server's
response writer has not yet matched the client's response reader; Fast DDS then drops the
response after 100 ms and the call never completes (ros2/rmw_fastrtps#842, open; seen in
this project's CI). :func:`call_idempotent` sends an unanswered request again every
:data:`RESEND_S` until its timeout, which is safe for requests whose repetition changes
nothing (engage the brake, get the state).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

__all__ = ['RESEND_S', 'call_idempotent']

#: An unanswered request is sent again after this long [s].
RESEND_S = 2.0


def call_idempotent(
    client: Any,
    request: Any,
    timeout_s: float,
    wait: Callable[[Callable[[], bool], float], bool],
    resend_s: float = RESEND_S,
) -> Any:
    """The response to ``request``, sent again while unanswered; ``None`` after
    ``timeout_s`` [s]. ``wait(cond, seconds)`` spins (or sleeps) until ``cond()`` or the
    time is up and returns ``cond()``."""
    end = time.monotonic() + timeout_s
    while True:
        future = client.call_async(request)
        if wait(future.done, max(0.0, min(resend_s, end - time.monotonic()))):
            return future.result()
        client.remove_pending_request(future)
        if time.monotonic() >= end:
            return None
