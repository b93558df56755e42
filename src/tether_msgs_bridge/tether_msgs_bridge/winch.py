"""Winch commands and state: the message layout, its validation and a client.

The simulator node (with a scenario ``winch``) subscribes to :data:`COMMAND_TOPIC`
(``winch/command``, ``sensor_msgs/JointState``) and publishes :data:`STATE_TOPIC`
(``winch/state``, ``sensor_msgs/JointState``); it serves :data:`BRAKE_SERVICE`
(``winch/set_brake``, ``std_srvs/SetBool``). One joint, named :data:`JOINT_NAME`:

* state: ``position`` = paid-out length [m] (unstretched cable, anchor to confluence),
  ``velocity`` = line speed [m/s] (positive paying out), ``effort`` = line tension at the
  drum [N];
* command: ``velocity`` = one line-speed command [m/s] (positive paying out); ``name``
  empty or ``['winch']``; ``position`` and ``effort`` empty (a command sets no length
  and no torque).

Why a ``JointState`` command: it is the standard message of the state it commands (one
joint, velocity in SI units, what ros2_control's joint-state tools and ``ros2 topic pub``
speak), a closed loop streams it like any velocity command, and the command carries the
joint's name, so a message meant for another joint is refused rather than obeyed. The
brake is a ``SetBool`` service instead: engaging it is a discrete action the caller must
know was done, which a best-effort stream cannot promise.

:func:`validate_command` is the one validation (pure Python, no ROS import): a command
it refuses never reaches the physics, and the reason is what the node logs.
"""

from __future__ import annotations

import math
import time
from typing import Any

from tether_msgs_bridge.services import call_idempotent

COMMAND_TOPIC = 'winch/command'
STATE_TOPIC = 'winch/state'
BRAKE_SERVICE = 'winch/set_brake'
JOINT_NAME = 'winch'


class WinchCommandError(ValueError):
    """A winch command that cannot be obeyed; the message says why."""


def validate_command(
    name: Any, position: Any, velocity: Any, effort: Any, max_speed_m_s: float
) -> float:
    """The line speed [m/s] of a ``JointState`` command's fields, or WinchCommandError.

    ``name``, ``position``, ``velocity``, ``effort`` are the message's sequences (any
    sequence type; rclpy gives lists and ``array.array``).
    """
    try:
        names = [str(n) for n in name]
        pos, vel, eff = list(position), list(velocity), list(effort)
    except TypeError:
        raise WinchCommandError('expected a sensor_msgs/JointState') from None
    if names not in ([], [JOINT_NAME]):
        raise WinchCommandError(f'name must be empty or [{JOINT_NAME!r}], got {names[:4]!r}')
    if pos or eff:
        raise WinchCommandError(
            'a winch command is a line speed: position and effort must be empty'
        )
    if len(vel) != 1:
        raise WinchCommandError(f'velocity must hold exactly one line speed, got {len(vel)}')
    u = vel[0]
    if isinstance(u, bool) or not isinstance(u, (int, float)):
        raise WinchCommandError(f'velocity must be a number, got {type(u).__name__}')
    u = float(u)
    if not math.isfinite(u):
        raise WinchCommandError(f'line speed {u!r} is not finite')
    if abs(u) > max_speed_m_s:
        raise WinchCommandError(
            f'line speed {u:g} m/s is beyond the winch limit +-{max_speed_m_s:g} m/s'
        )
    return u


def command_message(speed_m_s: float) -> Any:
    """A winch command: ``JointState(name=['winch'], velocity=[speed_m_s])``."""
    from sensor_msgs.msg import JointState

    return JointState(name=[JOINT_NAME], velocity=[float(speed_m_s)])


def state_message(stamp_s: float, paid_out_m: float, speed_m_s: float, tension_n: float) -> Any:
    """The winch state as ``JointState`` (module docstring), stamped in simulation time."""
    from sensor_msgs.msg import JointState

    from .messages import header

    return JointState(
        header=header(stamp_s, ''),
        name=[JOINT_NAME],
        position=[float(paid_out_m)],
        velocity=[float(speed_m_s)],
        effort=[float(tension_n)],
    )


def COMMAND_QOS() -> Any:  # noqa: N802 - an rclpy QoSProfile, built lazily
    """Reliable, depth 10: every command of a stream arrives, in order."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


class WinchClient:
    """Command a simulator's winch from any rclpy node: line speed, brake, state.

    The node must be spun by an executor (in another thread, or by the calls themselves
    with ``spin=True``, the default for scripts).
    """

    def __init__(self, node: Any) -> None:
        from rclpy.qos import qos_profile_sensor_data
        from sensor_msgs.msg import JointState
        from std_srvs.srv import SetBool

        self.node = node
        self._pub = node.create_publisher(JointState, COMMAND_TOPIC, COMMAND_QOS())
        self._brake = node.create_client(SetBool, BRAKE_SERVICE)
        self._SetBool = SetBool
        self.state: Any = None  # the last winch/state message
        self._sub = node.create_subscription(
            JointState, STATE_TOPIC, self._on_state, qos_profile_sensor_data
        )

    def _on_state(self, msg: Any) -> None:
        self.state = msg

    def _wait(self, cond: Any, timeout_s: float, spin: bool) -> bool:
        import rclpy

        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if cond():
                return True
            if spin:
                rclpy.spin_once(self.node, timeout_sec=0.05)
            else:
                time.sleep(0.02)
        return bool(cond())

    def wait_for_simulator(self, timeout_s: float = 10.0, spin: bool = True) -> bool:
        """Wait until a simulator subscribes to the command topic."""
        return self._wait(lambda: self._pub.get_subscription_count() > 0, timeout_s, spin)

    def set_speed(self, speed_m_s: float, timeout_s: float = 10.0, spin: bool = True) -> None:
        """Publish a line-speed command [m/s] and wait until the simulator has it (the
        reliable topic's acknowledgement, so a process may exit right after); TimeoutError
        if no simulator listens or none acknowledges."""
        from rclpy.duration import Duration

        if not self.wait_for_simulator(timeout_s, spin):
            raise TimeoutError(f'no simulator on {self._pub.topic_name} within {timeout_s} s')
        self._pub.publish(command_message(speed_m_s))
        if not self._pub.wait_for_all_acked(Duration(seconds=timeout_s)):
            raise TimeoutError(
                f'the simulator did not acknowledge {self._pub.topic_name} within {timeout_s} s'
            )

    def set_brake(
        self, engaged: bool, timeout_s: float = 10.0, spin: bool = True
    ) -> tuple[bool, str]:
        """Engage or release the brake; returns the service's (success, message)."""
        if not self._brake.wait_for_service(timeout_sec=timeout_s):
            raise TimeoutError(f'no {self._brake.srv_name} service within {timeout_s} s')
        # sent again while unanswered (idempotent), as the discovery race can drop a response
        res = call_idempotent(
            self._brake,
            self._SetBool.Request(data=bool(engaged)),
            timeout_s,
            lambda cond, seconds: self._wait(cond, seconds, spin),
        )
        if res is None:
            raise TimeoutError(f'no answer from {self._brake.srv_name} within {timeout_s} s')
        return bool(res.success), str(res.message)

    def wait_for_state(self, timeout_s: float = 10.0, spin: bool = True) -> Any:
        """The next winch state message; TimeoutError if none comes."""
        self.state = None
        if not self._wait(lambda: self.state is not None, timeout_s, spin):
            raise TimeoutError(f'no {self._sub.topic_name} within {timeout_s} s')
        return self.state


def winch_client(node: Any) -> WinchClient:
    """The node's one :class:`WinchClient` (created on first use)."""
    client = getattr(node, '_tether_winch_client', None)
    if client is None:
        client = WinchClient(node)
        node._tether_winch_client = client
    return client
