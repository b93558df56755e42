"""QoS-event handlers: only where someone acts on them.

rclpy gives every publisher and subscription two event handlers by default (an incompatible
QoS, an incompatible type: each logs a warning). Each is a waitable that the
SingleThreadedExecutor enters, counts, adds and polls every time it wakes, and it wakes a
few hundred times a second in a real-time node. With the simulator's ~20 publishers and
the wind node's, they took a fifth to a third of the process's CPU
(`benchmarks/bench_sim_node.py`: 64-68 % of a core with every endpoint's handlers, 44-45 %
with none; these publishers' alone, a median 47 -> 36 %; docs/MODEL.md, Simulator node).
So the nodes' publishers carry none: the subscribing side
(rclpy, rclcpp, rviz and ``ros2 topic echo`` keep their defaults) still reports an
incompatible offer. Subscriptions that users feed (wind profile, gust and winch commands)
keep rclpy's defaults, so a mismatched publisher is reported where the data is missed.
"""

from __future__ import annotations

from typing import Any

__all__ = ['no_publisher_events', 'no_subscription_events']


def no_publisher_events() -> Any:
    """``event_callbacks`` for a publisher: no event handlers at all."""
    from rclpy.event_handler import PublisherEventCallbacks

    return PublisherEventCallbacks(use_default_callbacks=False)


def no_subscription_events(**callbacks: Any) -> Any:
    """``event_callbacks`` for a subscription: only the given handlers (e.g.
    ``incompatible_qos=...``), none of rclpy's defaults."""
    from rclpy.event_handler import SubscriptionEventCallbacks

    return SubscriptionEventCallbacks(use_default_callbacks=False, **callbacks)
