"""The real-time simulator node: steps the physics core locked to the wall clock.

A thin rclpy ``Node`` around :class:`tether_sim.simulation.Simulation`: the schedule is a
:class:`tether_sim.realtime.Pacer`, the wind a :class:`tether_sim.realtime.TopicWind`, the
messages come from :func:`tether_sim.telemetry.state_messages`. Its topics, their types
and QoS are the table :data:`tether_sim.interface.STATE_TOPICS` (rendered in docs/ROS.md);
it subscribes to the wind profile (:data:`tether_sim.interface.WIND`) and serves
:data:`tether_sim.interface.SIM_SERVICES` (``~/pause``, ``~/resume``, ``~/reset``). With a
scenario winch it also publishes ``winch/state``, takes line-speed commands on
``winch/command`` (validated by :func:`tether_msgs_bridge.winch.validate_command`: a
refused command is logged with its reason and never reaches the physics) and serves
``winch/set_brake``.
"""

from __future__ import annotations

import importlib
import math
import sys
import time
from typing import Any

import numpy as np
from rcl_interfaces.msg import IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from std_srvs.srv import Trigger

from tether_msgs_bridge import messages as M
from tether_msgs_bridge import winch as W
from tether_msgs_bridge.events import no_publisher_events
from tether_msgs_bridge.gust import MAX_WIND_SPEED_M_S

from .interface import LATCHED, SIM_SERVICES, STATE_TOPICS, WINCH_COMMAND, WINCH_STATE, WIND
from .node_util import describe as _desc
from .node_util import spin_node
from .outputs import max_tension
from .physics.errors import SimulationError
from .realtime import Pacer, TopicWind
from .scenario import ScenarioError, load
from .simulation import Simulation, build_wind
from .telemetry import state_messages, static_transforms

OK, WARN, ERROR = 0, 1, 2
AFAP_PERIOD_S = 0.0005  # cycle period when running as fast as possible [s]
MAX_STEPS_PER_REQUEST = 100_000  # steps one StepSimulation call may ask for (blocks the node)
HELD_PUBLISH_PERIOD_S = 1.0  # while paused, the held state is published this often [s wall]


class SimulatorNode(Node):
    """Runs one scenario in real time (or faster) and publishes its state."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('tether_sim', **kwargs)
        p = self.declare_parameter
        p('scenario', 'case_b', _desc('scenario YAML path or bundled name', read_only=True))
        p('set', [''], _desc('scenario overrides KEY=VALUE, as tether-sim --set', read_only=True))
        p(
            'real_time_factor',
            1.0,
            _desc('sim seconds per wall second; 0 = as fast as possible', 0.0, 1000.0),
        )
        p('publish_rate_hz', 50.0, _desc('state topics, per wall second [Hz]', 0.1, 1000.0))
        p('marker_rate_hz', 2.0, _desc('MarkerArray rate, per wall second [Hz]', 0.0, 100.0))
        p('diagnostics_rate_hz', 1.0, _desc('diagnostics rate [Hz]', 0.1, 100.0))
        p(
            'loop_rate_hz',
            100.0,
            _desc('wall-clock rate of the stepping loop [Hz]', 1.0, 1000.0, read_only=True),
        )
        p(
            'fast_steps_per_cycle',
            1,
            ParameterDescriptor(
                description='as fast as possible: physics steps per cycle before yielding to '
                'the executor (so /clock and the wind topic keep up)',
                read_only=True,
                integer_range=[IntegerRange(from_value=1, to_value=100000, step=1)],
            ),
        )
        p(
            'max_lag_s',
            1.0,
            _desc(
                'lag behind the wall clock [sim s] after which the schedule '
                'is re-anchored (and a warning logged)',
                0.01,
                1e6,
            ),
        )
        p('wind_topic', WIND.name, _desc('wind profile topic', read_only=True))
        p(
            'wind_timeout_s',
            2.0,
            _desc("wind older than this [sim s] falls back to the scenario's wind", 0.0, 1e6),
        )
        p(
            'max_wind_speed_m_s',
            MAX_WIND_SPEED_M_S,
            _desc(
                "wind messages above this are rejected [m/s]; keep it the wind node's",
                0.0,
                1000.0,
            ),
        )
        p(
            'tension_limit_n',
            0.0,
            _desc("tension alarm [N]; 0 = the scenario tether's tensile_limit_n", 0.0, 1e9),
        )
        p('tension_warn_fraction', 0.9, _desc('warn above this fraction of the limit', 0.0, 1.0))
        p('world_frame', 'world', _desc('fixed frame id', read_only=True))
        p(
            'balloon_frame',
            '',
            _desc(
                "balloon body frame id; empty: 'balloon', prefixed by the node's namespace "
                "(e.g. 'b1/balloon' under /b1) so several balloons share one tf tree",
                read_only=True,
            ),
        )
        p(
            'clock_mode',
            'publish',
            _desc(
                "'publish': pace to the wall clock and publish /clock (one simulator per "
                "ROS graph); 'follow': pace to the /clock of another simulator (lock-step, "
                'real_time_factor unused) and publish none',
                read_only=True,
            ),
        )
        p('start_paused', False, _desc('start paused (call ~/resume)', read_only=True))

        gp = self.get_parameter
        overrides = [s for s in gp('set').value if s]
        self.scenario = load(gp('scenario').value, overrides)
        sc = self.scenario
        self.world = gp('world_frame').value
        ns = self.get_namespace().strip('/')
        #: prefix of the frames this node publishes ('b1/' under /b1): balloon, confluence,
        #: anchor; the fixed world frame is shared
        self.frame_prefix = f'{ns}/' if ns else ''
        self.balloon_frame = gp('balloon_frame').value or f'{self.frame_prefix}balloon'
        #: diagnostic status names: 'tether_sim: ...' at the root, 'b1/tether_sim: ...' in /b1
        self.status_prefix = f'{ns}/tether_sim' if ns else 'tether_sim'
        clock_mode = gp('clock_mode').value
        if clock_mode not in ('publish', 'follow'):
            raise ScenarioError(f"clock_mode must be 'publish' or 'follow', got {clock_mode!r}")
        limit = float(gp('tension_limit_n').value)
        self.tension_limit = limit if limit > 0 else sc.system.tether.tensile_limit_n
        self.warn_fraction = float(gp('tension_warn_fraction').value)
        self.max_wind = float(gp('max_wind_speed_m_s').value)
        self.wind = TopicWind(build_wind(sc), float(gp('wind_timeout_s').value))

        t0 = time.perf_counter()
        self.sim = Simulation(sc, wind=self.wind)
        self.dt = sc.solver.dt_s
        loop_period = 1.0 / gp('loop_rate_hz').value
        self.pacer = Pacer(
            self.dt,
            float(gp('real_time_factor').value),
            loop_period,
            float(gp('max_lag_s').value),
            int(gp('fast_steps_per_cycle').value),
        )
        self.get_logger().info(
            f'scenario {sc.name} ({sc.source}): N = {sc.system.tether.n_segments}, '
            f'dt = {sc.solver.dt_s} s, initial state {sc.initial_state} '
            f'({time.perf_counter() - t0:.2f} s); real_time_factor {self.rtf:g}'
        )

        from std_msgs.msg import Float64MultiArray

        self.pubs: dict[str, Any] = {}
        for topic in STATE_TOPICS.values():
            try:
                module = importlib.import_module(f'{topic.package}.msg')
            except ImportError:
                if topic.needs is None:
                    raise
                continue  # an optional message package (tf2_msgs) that is not installed
            cls = getattr(module, topic.type.split('/')[-1])
            self.pubs[topic.name] = self.create_publisher(
                cls, topic.name, topic.qos, event_callbacks=no_publisher_events()
            )
        self.pub_clock = self.pubs.pop('/clock')
        if clock_mode == 'follow':
            self.destroy_publisher(self.pub_clock)
            self.pub_clock = None
            self.pacer.follow()
            from rosgraph_msgs.msg import Clock as ClockMsg

            self.sub_clock = self.create_subscription(
                ClockMsg,
                '/clock',
                lambda m: self.pacer.follow(M.stamp_to_sec(m.clock)),
                STATE_TOPICS['/clock'].qos,
            )
        self.winch_rejected = 0
        self.last_winch_reject = ''
        self._winch_events = 0
        if self.sim.winch is not None:
            from sensor_msgs.msg import JointState
            from std_srvs.srv import SetBool

            self.pubs[WINCH_STATE.name] = self.create_publisher(
                JointState,
                WINCH_STATE.name,
                WINCH_STATE.qos,
                event_callbacks=no_publisher_events(),
            )
            self.sub_winch = self.create_subscription(
                JointState, WINCH_COMMAND.name, self._on_winch_command, WINCH_COMMAND.qos
            )
            self.create_service(SetBool, W.BRAKE_SERVICE, self._srv_brake)
        self.pub_diag = self.pubs['/diagnostics']
        pub_static = self.pubs.pop('/tf_static', None)
        if pub_static is not None:  # transient-local: late subscribers get it too
            pub_static.publish(static_transforms(self.world, self.frame_prefix))
        self.sub_wind = self.create_subscription(
            Float64MultiArray, gp('wind_topic').value, self._on_wind, LATCHED
        )
        handlers = {'~/pause': self._srv_pause, '~/resume': self._srv_resume,
                    '~/reset': self._srv_reset}  # fmt: skip
        for srv in SIM_SERVICES:
            self.create_service(Trigger, srv.name, handlers[srv.name])
        from .sim_control import serve_simulation_interfaces

        self.sim_control = serve_simulation_interfaces(self)
        self.add_on_set_parameters_callback(self._on_params)

        # bookkeeping
        self.paused = bool(gp('start_paused').value)
        self.failure: str | None = None
        self.wind_rejected = 0
        self.last_wind_reject = ''
        self.published = 0
        self._tension_now = 0.0
        self.max_tension_seen = 0.0
        self._last_source = self.wind.source_at(self.sim.t)
        self._iters_window: list[int] = []
        self._cycle_cpu: list[float] = []
        wall = time.monotonic()
        period = lambda hz: 1.0 / hz if hz > 0 else math.inf  # noqa: E731
        self._pub_period = period(gp('publish_rate_hz').value)
        self._marker_period = period(gp('marker_rate_hz').value)
        self._diag_period = period(gp('diagnostics_rate_hz').value)
        self._next_pub = self._next_marker = self._next_diag = wall
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.timer = self.create_timer(loop_period, self._tick, clock=steady)
        # as-fast-as-possible mode runs short cycles back to back on a second timer
        self.fast_timer = self.create_timer(AFAP_PERIOD_S, self._tick, clock=steady)
        self._select_timer()
        self._publish_state(force=True)

    # the schedule's figures, as diagnostics and tests read them
    @property
    def rtf(self) -> float:
        return self.pacer.rtf

    @property
    def achieved_rtf(self) -> float:
        return self.pacer.achieved_rtf

    @property
    def lag(self) -> float:
        return self.pacer.lag

    @property
    def reanchors(self) -> int:
        return self.pacer.reanchors

    @property
    def dropped_publishes(self) -> int:
        return self.pacer.dropped_publishes

    # ------------------------------------------------------------------ callbacks
    def _on_params(self, params: list[Any]) -> SetParametersResult:
        """Apply run-time changes (ranges are checked by the descriptors)."""
        period = lambda hz: 1.0 / hz if hz > 0 else math.inf  # noqa: E731
        for prm in params:
            v = prm.value
            if prm.name == 'real_time_factor':
                self.pacer.set_rtf(float(v), self.sim.t)
                self._select_timer()
                self.get_logger().info(f'real_time_factor set to {float(v):g}')
            elif prm.name == 'publish_rate_hz':
                self._pub_period = period(float(v))
            elif prm.name == 'marker_rate_hz':
                self._marker_period = period(float(v))
            elif prm.name == 'diagnostics_rate_hz':
                self._diag_period = period(float(v))
            elif prm.name == 'max_lag_s':
                self.pacer.max_lag = float(v)
            elif prm.name == 'wind_timeout_s':
                self.wind.timeout_s = float(v)
            elif prm.name == 'max_wind_speed_m_s':
                self.max_wind = float(v)
            elif prm.name == 'tension_limit_n':
                lim = float(v)
                self.tension_limit = (
                    lim if lim > 0 else self.scenario.system.tether.tensile_limit_n
                )
            elif prm.name == 'tension_warn_fraction':
                self.warn_fraction = float(v)
        return SetParametersResult(successful=True)

    def _on_wind(self, msg: Any) -> None:
        try:
            levels = M.parse_wind_profile(msg, self.max_wind)
        except Exception as e:  # noqa: BLE001 - WindProfileError, or anything malformed
            self.wind_rejected += 1
            self.last_wind_reject = str(e)
            self.get_logger().warn(f'wind profile rejected: {e}', throttle_duration_sec=5.0)
            return
        self.wind.update(levels, self.sim.t)

    def _on_winch_command(self, msg: Any) -> None:
        wd = self.sim.winch
        if wd is None:  # pragma: no cover - subscribed only with a winch
            return
        try:
            u = W.validate_command(
                msg.name, msg.position, msg.velocity, msg.effort, wd.params.max_speed_m_s
            )
            wd.winch.set_command(u)
        except Exception as e:  # noqa: BLE001 - WinchCommandError, or anything malformed
            self.winch_rejected += 1
            self.last_winch_reject = str(e)
            self.get_logger().warn(f'winch command rejected: {e}', throttle_duration_sec=2.0)
            return
        self.get_logger().info(
            f'winch: line speed command {u:g} m/s at t = {self.sim.t:.2f} s',
            throttle_duration_sec=2.0,
        )

    def _srv_brake(self, req: Any, res: Any) -> Any:
        wd = self.sim.winch
        if wd is None:  # pragma: no cover - served only with a winch
            res.success, res.message = False, 'no winch'
            return res
        wd.winch.set_brake(bool(req.data))
        res.success = True
        res.message = (
            f'brake {"engaged" if req.data else "released"} at t = {self.sim.t:.3f} s, '
            f'paid out {wd.winch.paid_out:.3f} m'
        )
        self.get_logger().info(f'winch: {res.message}')
        return res

    def _report_winch_events(self) -> None:
        wd = self.sim.winch
        if wd is None:
            return
        events = wd.winch.events
        for e in events[self._winch_events :]:
            self.get_logger().warn(f'winch: {e.message} at t = {e.t:.2f} s ({e.kind})')
        self._winch_events = len(events)

    # ------------------------------------------------------------------ control
    # One implementation of each action; the std_srvs/Trigger services and the
    # simulation_interfaces services (tether_sim.sim_control) both call these.
    def pause(self) -> tuple[bool, str]:
        self.paused = True
        self.pacer.lag = 0.0
        return True, f'paused at t = {self.sim.t:.3f} s'

    def resume(self) -> tuple[bool, str]:
        if self.failure is not None:
            return False, f'cannot resume a failed run ({self.failure}); reset'
        self.paused = False
        self.pacer.reanchor(self.sim.t)
        self.pacer.reset_rtf_window(self.sim.t)
        return True, f'resumed at t = {self.sim.t:.3f} s'

    def reset(self) -> tuple[bool, str]:
        try:
            self.sim.reset()
        except Exception as e:  # noqa: BLE001 - report any failure to the caller
            self._fail(SimulationError(0.0, 'reset', f'{type(e).__name__}: {e}'))
            return False, f'reset failed: {e}'
        self.failure = None
        self.max_tension_seen = 0.0
        self._winch_events = 0
        # the last wind table is from the old time line: stale until the next message
        self.wind.invalidate()
        self.pacer.reanchor(self.sim.t)
        self.pacer.reset_rtf_window(self.sim.t)
        self._publish_state(force=True)
        return True, 'reset to t = 0'

    def step_paused(self, steps: int) -> tuple[bool, str]:
        """Take ``steps`` physics steps now, while paused, and publish the result."""
        if not self.paused:
            return False, 'step only while paused (pause first)'
        if self.failure is not None:
            return False, f'the run failed ({self.failure}); reset'
        if not 1 <= steps <= MAX_STEPS_PER_REQUEST:
            return False, f'steps must be in 1..{MAX_STEPS_PER_REQUEST}, got {steps}'
        for _ in range(steps):
            try:
                self.sim.step()
            except SimulationError as e:
                self._fail(e)
                return False, str(e)
        if self.pub_clock is not None:
            self.pub_clock.publish(M.clock(self.sim.t))
        self._publish_state()
        return True, f'{steps} steps to t = {self.sim.t:.3f} s'

    def _srv_pause(self, req: Any, res: Any) -> Any:
        res.success, res.message = self.pause()
        return res

    def _srv_resume(self, req: Any, res: Any) -> Any:
        res.success, res.message = self.resume()
        return res

    def _srv_reset(self, req: Any, res: Any) -> Any:
        res.success, res.message = self.reset()
        return res

    def _select_timer(self) -> None:
        if self.rtf > 0 or self.pacer.following:
            self.fast_timer.cancel()
            if self.timer.is_canceled():
                self.timer.reset()
        else:
            self.timer.cancel()
            if self.fast_timer.is_canceled():
                self.fast_timer.reset()

    # ------------------------------------------------------------------ the loop
    def _tick(self) -> None:
        try:
            self._tick_impl()
        except Exception as e:  # noqa: BLE001 - stop the run cleanly, keep the node (and
            # any recording) alive, say why
            self._fail(SimulationError(self.sim.t, 'simulator node', f'{type(e).__name__}: {e}'))

    def _tick_impl(self) -> None:
        cpu0 = time.process_time()
        pacer = self.pacer
        pacer.start_cycle(self.sim.t)
        stepped = 0
        if not self.paused and self.failure is None:
            # as fast as possible, a cycle takes a few steps and then yields to the executor
            # so /clock, the wind node and the wind topic keep pace with simulated time
            while pacer.may_step(self.sim.t, stepped):
                try:
                    info = self.sim.step()
                except SimulationError as e:
                    self._fail(e)
                    break
                self._iters_window.append(info.newton_iters)
                stepped += 1
            if stepped:
                self._report_winch_events()
            if pacer.end_cycle(self.sim.t):
                self.get_logger().warn(
                    f'cannot keep up with real_time_factor {self.rtf:g}: more than '
                    f'{pacer.max_lag:g} s behind; re-anchoring the schedule (simulated time '
                    'is never skipped)',
                    throttle_duration_sec=10.0,
                )
        source = self.wind.source_at(self.sim.t)
        if source != self._last_source:
            msg = f'wind source: {self._last_source} -> {source}'
            if 'scenario' in source:
                self.get_logger().warn(msg)
            else:
                self.get_logger().info(msg)
            self._last_source = source
        if stepped and self.pub_clock is not None:
            self.pub_clock.publish(M.clock(self.sim.t))
        now = time.monotonic()
        if stepped and now >= self._next_pub:
            if not pacer.skip_publish():
                self._publish_state()
            self._next_pub = max(self._next_pub + self._pub_period, now)
        elif (
            self.paused and self.failure is None and now >= self._next_pub + HELD_PUBLISH_PERIOD_S
        ):
            # paused: the held state (and its time) now and then, so viewers and tf stay alive
            if self.pub_clock is not None:
                self.pub_clock.publish(M.clock(self.sim.t))
            self._publish_state()
            self._next_pub = now
        if now >= self._next_diag:
            self._publish_diagnostics(now)
            self._next_diag = max(self._next_diag + self._diag_period, now)
        self._cycle_cpu.append(time.process_time() - cpu0)

    def _fail(self, e: SimulationError) -> None:
        self.failure = str(e)
        self.get_logger().error(f'{e}; the simulation is stopped (call ~/reset)')
        self._publish_diagnostics(time.monotonic())

    # ------------------------------------------------------------------ publishing
    def _publish_state(self, force: bool = False) -> None:
        sim = self.sim
        sn = sim.snapshot()
        now = time.monotonic()
        with_markers = force or now >= self._next_marker
        msgs = state_messages(
            sim,
            sn,
            self.world,
            self.balloon_frame,
            self.tension_limit,
            markers=with_markers,
            frame_prefix=self.frame_prefix,
        )
        for topic, msg in msgs:
            if topic != '/clock':  # /clock goes out every cycle, in _tick_impl
                self.pubs[topic].publish(msg)
        if with_markers:
            self._next_marker = max(self._next_marker + self._marker_period, now)
        self._tension_now = max_tension(sn, sim.system)
        self.max_tension_seen = max(self.max_tension_seen, self._tension_now)
        self.published += 1

    def _publish_diagnostics(self, now: float) -> None:
        self.pacer.sample_rtf(self.sim.t)
        c = self.sim.integrator.counters
        iters = self._iters_window
        cpu = self._cycle_cpu
        values: dict[str, object] = {
            'sim_time_s': self.sim.t,
            'requested_real_time_factor': self.rtf,
            'achieved_real_time_factor': self.achieved_rtf,
            'lag_s': self.lag,
            'newton_iterations_per_step': float(np.mean(iters)) if iters else 0.0,
            'jacobians': c.njev,
            'rejected_attempts': c.rejected,
            'reanchors': self.reanchors,
            'dropped_publishes': self.dropped_publishes,
            'published': self.published,
            'cpu_per_cycle_ms': 1e3 * float(np.mean(cpu)) if cpu else 0.0,
            'wind_source': self.wind.source_at(self.sim.t),
            'wind_rejected': self.wind_rejected,
            'last_wind_reject': self.last_wind_reject,
            'paused': self.paused,
        }
        if self.sim.winch is not None:
            w = self.sim.winch.winch
            values.update(
                {
                    'winch_paid_out_m': w.paid_out,
                    'winch_line_speed_m_s': w.speed,
                    'winch_command_m_s': w.command,
                    'winch_brake': w.brake,
                    'winch_limit': w.at_limit or 'none',
                    'winch_rejected': self.winch_rejected,
                    'last_winch_reject': self.last_winch_reject,
                    'n_segments': self.sim.system.n_seg,
                }
            )
        self._iters_window = []
        self._cycle_cpu = []
        if self.failure is not None:
            level, text = ERROR, f'simulation stopped: {self.failure}'
        elif self.paused:
            level, text = OK, 'paused'
        elif (
            self.rtf > 0
            and not self.pacer.following
            and self.achieved_rtf < 0.9 * self.rtf
            and self.sim.t > 1.0
        ):
            level, text = (
                WARN,
                (f'behind real time: {self.achieved_rtf:.2f}x of {self.rtf:g}x requested'),
            )
        elif 'stale' in self.wind.source_at(self.sim.t):
            level, text = WARN, 'wind topic stale; using the scenario wind'
        else:
            level, text = OK, 'running'
        t_max = self._tension_now  # at the last published state (anchor to confluence)
        limit = self.tension_limit
        if t_max > limit:
            tl, tt = ERROR, f'tension {t_max:.0f} N exceeds the {limit:.0f} N limit'
        elif t_max > self.warn_fraction * limit:
            tl, tt = WARN, f'tension {t_max:.0f} N above {self.warn_fraction:.0%} of the limit'
        else:
            tl, tt = OK, f'max tension {t_max:.0f} N'
        self.pub_diag.publish(
            M.diagnostics(
                self.sim.t,
                [
                    (level, f'{self.status_prefix}: simulator', text, values),
                    (
                        tl,
                        f'{self.status_prefix}: tether tension',
                        tt,
                        {
                            'max_tension_n': t_max,
                            'limit_n': limit,
                            'max_tension_seen_n': self.max_tension_seen,
                        },
                    ),
                ],
            )
        )


def main(args: list[str] | None = None) -> int:
    return spin_node(SimulatorNode, 'sim_node', args)


if __name__ == '__main__':
    sys.exit(main())
