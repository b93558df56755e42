"""Stopping a run cleanly on SIGINT/SIGTERM: :func:`tether_msgs_bridge.signals.stop_requests`
(one definition, shared with ``tether-record``)."""

from __future__ import annotations

from tether_msgs_bridge.signals import stop_requests

__all__ = ['stop_requests']
