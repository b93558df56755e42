"""A closed loop on the winch: pay out when the tension nears a threshold, reel back in
when it falls. A demonstration of the winch interface, not a tuned controller.

Start a live run with a winch, then this node:

    tether-sim live case_c --set winch.max_torque_n_m=15000 --duration 100 &
    python examples/tension_limiter.py [--threshold 11000 --release 8000]

It subscribes to ``winch/state`` (``sensor_msgs/JointState``: position = paid-out length
[m], velocity = line speed [m/s], effort = tension at the drum [N]) and publishes line
speed commands on ``winch/command`` (:mod:`tether_msgs_bridge.winch`) at every state
message:

* tension above ``--threshold``: pay out at ``--gain`` m/s per kN above it, at most
  ``--max-speed``;
* tension below ``--release`` and more line out than at the start: reel in at
  ``--reel-in`` m/s (slower as the start length nears), back to where it began;
* otherwise hold (speed 0).

On exit it prints one JSON line: the largest tension it saw, the time above
``--limit`` (the cable's tensile limit), the most line it paid out and the length it
ended at.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState

from tether_msgs_bridge.winch import COMMAND_QOS, COMMAND_TOPIC, STATE_TOPIC, command_message


def limiter_speed(
    tension_n: float,
    paid_out_m: float,
    home_m: float,
    threshold_n: float,
    release_n: float,
    gain_m_s_per_kn: float,
    max_speed_m_s: float,
    reel_in_m_s: float,
) -> float:
    """The limiter's line-speed command [m/s] (module docstring); pure, for tests."""
    if tension_n > threshold_n:
        return min(max_speed_m_s, gain_m_s_per_kn * (tension_n - threshold_n) / 1000.0)
    extra = paid_out_m - home_m
    if tension_n < release_n and extra > 0.0:
        # slow down over the last metre so the line comes home without overshoot
        return -min(reel_in_m_s, max(0.05, extra))
    return 0.0


class TensionLimiter(Node):
    """Reads ``winch/state``, commands ``winch/command`` (module docstring)."""

    def __init__(self, args: argparse.Namespace, **kwargs: Any) -> None:
        super().__init__('tension_limiter', **kwargs)
        self.args = args
        self.pub = self.create_publisher(JointState, COMMAND_TOPIC, COMMAND_QOS())
        self.sub = self.create_subscription(
            JointState, STATE_TOPIC, self._on_state, qos_profile_sensor_data
        )
        self.home: float | None = None
        self.max_tension = 0.0
        self.max_paid_out = 0.0
        self.time_over_s = 0.0
        self.last_t: float | None = None
        self.last_length = 0.0
        self.last_command = 0.0
        self.states = 0

    def _on_state(self, msg: JointState) -> None:
        if len(msg.position) != 1 or len(msg.effort) != 1:
            return
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        length, tension = float(msg.position[0]), float(msg.effort[0])
        if self.home is None:
            self.home = length
            self.get_logger().info(f'start length {length:.2f} m, tension {tension:.0f} N')
        a = self.args
        if self.last_t is not None and t > self.last_t and tension > a.limit:
            self.time_over_s += t - self.last_t
        self.last_t = t
        self.states += 1
        self.max_tension = max(self.max_tension, tension)
        self.max_paid_out = max(self.max_paid_out, length - self.home)
        self.last_length = length
        u = limiter_speed(
            tension,
            length,
            self.home,
            a.threshold,
            a.release,
            a.gain,
            a.max_speed,
            a.reel_in,
        )
        if u != self.last_command or self.states % 10 == 0:
            self.pub.publish(command_message(u))
            self.last_command = u

    def report(self) -> dict[str, float]:
        home = self.home if self.home is not None else 0.0
        return {
            'max_tension_n': self.max_tension,
            'time_over_limit_s': self.time_over_s,
            'max_paid_out_m': self.max_paid_out,
            'final_length_m': self.last_length,
            'start_length_m': home,
            'states': self.states,
        }


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--threshold', type=float, default=11000.0, help='pay out above [N]')
    ap.add_argument('--release', type=float, default=8000.0, help='reel in below [N]')
    ap.add_argument('--gain', type=float, default=0.5, help='pay-out speed per kN over [m/s]')
    ap.add_argument('--max-speed', type=float, default=2.0, help='largest command [m/s]')
    ap.add_argument('--reel-in', type=float, default=0.5, help='reel-in speed [m/s]')
    ap.add_argument('--limit', type=float, default=13800.0, help='tensile limit reported [N]')
    ap.add_argument('--duration', type=float, default=0.0, help='stop after [wall s]; 0: never')
    return ap


def main(argv: list[str] | None = None) -> int:
    from rclpy.utilities import remove_ros_args

    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser().parse_args(remove_ros_args(['tension_limiter', *argv])[1:])
    rclpy.init(args=['tension_limiter', *argv])
    node = TensionLimiter(args)
    try:
        if args.duration > 0:
            import time

            end = time.monotonic() + args.duration
            while rclpy.ok() and time.monotonic() < end:
                rclpy.spin_once(node, timeout_sec=0.05)
        else:
            rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        print(json.dumps(node.report()))
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
