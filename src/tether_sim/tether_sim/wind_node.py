"""Wind profile + gust injector node.

Publishes ``/wind/profile`` (std_msgs/Float64MultiArray, dims [level][z, u, v, w], heights
in m above ground, velocities in m/s in the world frame; reliable, transient-local) at a
steady rate **in simulation time** (``use_sim_time`` is on by default, so gust times follow
``/clock``: a gust scheduled for t = 2 s lands at the same simulated instant whatever the
real-time factor). The mean wind is the paper's log profile (Eq. 26), uniform, or none;
active gusts are added on top. Gust commands arrive on ``/wind/gust_command`` and are
answered on ``/wind/gust_status`` (JSON schema: :mod:`tether_msgs_bridge.gust`); gusts are
validated exactly as a scenario's ``wind.gusts`` entries.

Commands are subscribed twice, volatile (which matches every publisher, ``ros2 topic pub``
included) and transient local: a volatile reader drops a command that its publisher sent
before the reader had discovered the publisher (the publisher may see the wind node first;
under load this lasted seconds and the command was lost), and the transient-local reader
receives it from the publisher's history. Each command is handled once
(:mod:`tether_msgs_bridge.dedupe`), and history sent before this node started is ignored
(by its source timestamp: a restarted wind node never replays old commands).

Between levels the simulator interpolates linearly; the node adds levels 1 cm either side
of every active gust band edge so a band's edge stays sharp, as in the batch model.

Limits (docs/ROS.md, "Limits"): every command gets exactly one answer; commands beyond a
token-bucket rate are answered ``rejected: rate limit``; at most
:data:`~tether_msgs_bridge.gust.MAX_ACTIVE_GUSTS` gusts are active, and commanded gusts are
dropped once over (scenario gusts are kept, so that they replay after a simulator reset);
a gust that could push the profile past ``max_wind_speed_m_s`` (the simulator's limit) is
refused. No callback can stop the node: an unexpected exception is logged, answered on
the status topic and counted on ``/diagnostics``; a gust whose wind fails is dropped.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray, String

from tether_msgs_bridge import gust as G
from tether_msgs_bridge import messages as M
from tether_msgs_bridge.dedupe import Deduplicator, sent_before
from tether_msgs_bridge.events import no_publisher_events, no_subscription_events

from .interface import RELIABLE, WIND
from .node_util import describe as _desc
from .node_util import spin_node
from .physics.turbulence import TurbulenceField, TurbulentWind
from .physics.wind import CalmAir, Gust, GustyWind, WindField
from .scenario import ProfileParams, ScenarioError, load, parse_gust
from .simulation import build_gust, build_profile, build_turbulence

BAND_EDGE_M = 0.01  # extra levels this far either side of a gust band edge [m]
DIAGNOSTICS_PERIOD_S = 1.0  # /diagnostics period [s, wall clock]
RECENT_S = 10.0  # an internal error or rate limiting this recent [s] is a diagnostic
ERROR_STATUS_PERIOD_S = 1.0  # at most one unsolicited error status per this period [s]


class WindNode(Node):
    """Samples the mean wind plus active gusts at altitude levels and publishes them."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('wind', **kwargs)
        # commands sent before now (source time, wall clock) are history: never replayed
        self._started_ns = time.time_ns()
        # simulation time by default; the command line (-p use_sim_time:=false), a params
        # file or the caller's overrides decide otherwise (rclpy keeps them all in one place)
        if 'use_sim_time' not in self._parameter_overrides:
            self.set_parameters([Parameter('use_sim_time', value=True)])
        p = self.declare_parameter
        p(
            'scenario',
            '',
            _desc(
                'take profile and gusts from this scenario (name or path); '
                'empty: use the profile_* parameters',
                read_only=True,
            ),
        )
        p(
            'profile_type',
            'log',
            _desc("'log' (paper Eq. 26), 'uniform' or 'none'", read_only=True),
        )
        p('friction_velocity_m_s', 0.4186, _desc('u* [m/s]', 0.0, 10.0, True))
        p('von_karman', 0.4, _desc('K_a [-]', 0.01, 1.0, True))
        p('charnock', 0.014, _desc('A_c [-]', 1e-6, 1.0, True))
        p('reference_height_m', 10.0, _desc('constant below this height [m]', 0.0, 1000.0, True))
        p('speed_m_s', 15.0, _desc('uniform wind speed [m/s]', 0.0, 100.0, True))
        p(
            'direction_deg',
            0.0,
            _desc('mean wind blows towards [deg from +x to +y]', -360.0, 360.0, True),
        )
        p('z_max_m', 700.0, _desc('highest level [m]', 1.0, 1e5, True))
        p('z_step_m', 10.0, _desc('level spacing [m]', 0.01, 1e4, True))
        p(
            'publish_rate_hz',
            100.0,
            _desc('profile rate, per simulated second [Hz]', 0.1, 1000.0, True),
        )
        p('profile_topic', WIND.name, _desc('output topic', read_only=True))
        p(
            'max_wind_speed_m_s',
            G.MAX_WIND_SPEED_M_S,
            _desc(
                'refuse gusts that could make the profile faster than this [m/s]; '
                "keep it equal to the simulator's max_wind_speed_m_s",
                0.0,
                1000.0,
                True,
            ),
        )
        p(
            'max_command_rate_hz',
            G.COMMAND_RATE_HZ,
            _desc(
                'sustained gust command rate [1/s, wall clock]; faster commands are '
                "answered 'rejected: rate limit'",
                0.01,
                1e6,
                True,
            ),
        )
        p(
            'command_burst',
            G.COMMAND_BURST,
            _desc('commands accepted back to back before the rate limit applies', read_only=True),
        )
        gp = self.get_parameter
        self.max_wind = float(gp('max_wind_speed_m_s').value)
        self.rate_hz = float(gp('max_command_rate_hz').value)
        self.burst = max(1, int(gp('command_burst').value))

        scen = gp('scenario').value
        self.gusts: dict[str, Gust] = {}
        self.kept: set[str] = set()  # scenario gusts: never dropped as finished
        self.turbulence: TurbulenceField | None = None
        if scen:
            sc = load(scen)
            self.base: WindField = build_profile(
                sc.wind.profile, sc.system.environment.gravity_m_s2
            )
            # the scenario's turbulence, generated once from its seed: the same field as a
            # batch run of the scenario, published along the anchor's vertical
            self.turbulence = build_turbulence(sc)
            for i, g in enumerate(sc.wind.gusts):
                self.gusts[f'scenario-{i}'] = build_gust(g)
            self.kept = set(self.gusts)
            desc = f'scenario {sc.name}'
        else:
            pr = ProfileParams(
                type=gp('profile_type').value,
                speed_m_s=gp('speed_m_s').value,
                direction_deg=gp('direction_deg').value,
                friction_velocity_m_s=gp('friction_velocity_m_s').value,
                von_karman=gp('von_karman').value,
                charnock=gp('charnock').value,
                reference_height_m=gp('reference_height_m').value,
            )
            if pr.type not in ('log', 'uniform', 'none'):
                raise ScenarioError(
                    f"profile_type: {pr.type!r} is not one of 'log', 'uniform', 'none'"
                )
            self.base = build_profile(pr)
            desc = f'{pr.type} profile'
        z_max, z_step = float(gp('z_max_m').value), float(gp('z_step_m').value)
        n_levels = int(math.floor(z_max / z_step + 1e-9)) + 1
        most = n_levels + 4 * G.MAX_ACTIVE_GUSTS
        if most > M.MAX_WIND_LEVELS:
            raise ScenarioError(
                f'z_max_m / z_step_m = {z_max:g} / {z_step:g} m give {n_levels} levels, '
                f'{most} with the band edges of {G.MAX_ACTIVE_GUSTS} gusts: more than the '
                f'{M.MAX_WIND_LEVELS} levels a /wind/profile table may have'
            )
        self.z_levels = np.arange(n_levels) * z_step
        self.mean = self.base
        if self.turbulence is not None:
            # publish at the turbulence grid's own heights too: the simulator's linear
            # interpolation between them is then the batch run's
            zt = np.asarray(self.turbulence.spec.heights_m, dtype=float)
            self.z_levels = np.unique(np.concatenate([self.z_levels, zt[zt >= 0.0]]))
            n_levels = len(self.z_levels)
            self.base = TurbulentWind(self.mean, self.turbulence)
            desc += f' + {self.turbulence.spec.model} turbulence (seed {sc.wind.turbulence.seed})'
        most = n_levels + 4 * G.MAX_ACTIVE_GUSTS
        if most > M.MAX_WIND_LEVELS:
            raise ScenarioError(
                f'{len(self.z_levels)} wind levels ({most} with the band edges of '
                f'{G.MAX_ACTIVE_GUSTS} gusts): more than the {M.MAX_WIND_LEVELS} levels a '
                '/wind/profile table may have (z_max_m, z_step_m, wind.turbulence.dz_m)'
            )
        if len(self.gusts) > G.MAX_ACTIVE_GUSTS:
            raise ScenarioError(
                f'{scen}: {len(self.gusts)} gusts, more than the {G.MAX_ACTIVE_GUSTS} the '
                'wind node holds'
            )
        bound, z_at = self.speed_bound(self.gusts, 0.0)
        if bound > self.max_wind:
            raise ScenarioError(
                f'{desc}: the wind could reach {bound:.1f} m/s at z = {z_at:g} m, above '
                f'max_wind_speed_m_s = {self.max_wind:g} m/s, which the simulator enforces'
            )

        # bookkeeping (reported on /diagnostics)
        self.commands = 0
        self.history_ignored = 0  # commands a publisher kept from before this node started
        self.accepted = 0
        self.rejected = 0
        self.rate_limited = 0
        self.internal_errors = 0
        self.finished = 0
        self.dropped = 0
        self.last_error = ''
        self._last_error_wall = -math.inf
        self._last_rate_wall = -math.inf
        self._last_error_status = -math.inf
        self._tokens = float(self.burst)
        self._tokens_wall = time.monotonic()
        self._answered = True
        self._last_refusal_log = -math.inf
        self._refusals_logged = 0

        # The command subscriptions come before the status publisher, so that on one host
        # a client that sees the status publisher (GustClient.wait_for_wind_node) mostly
        # sees them too; DDS announces publishers and subscriptions separately, so it is
        # not guaranteed. A command the client sends before it has discovered them (it may
        # have seen the recorder's command subscription) reaches the transient-local one as
        # history, which is why history counts from the node's start, not from here.
        self._dedupe = Deduplicator(window=2 * G.QUEUE_DEPTH)  # both queues full, apart
        self.sub = self.create_subscription(
            String, G.COMMAND_TOPIC, self._on_command, G.COMMAND_QOS(latched=False)
        )
        # volatile publishers cannot match this one (the other matches them): no warning
        self.sub_latched = self.create_subscription(
            String,
            G.COMMAND_TOPIC,
            self._on_latched_command,
            G.COMMAND_QOS(latched=True),
            event_callbacks=no_subscription_events(),
        )
        quiet = {'event_callbacks': no_publisher_events()}  # (tether_msgs_bridge.events)
        self.pub = self.create_publisher(
            Float64MultiArray, gp('profile_topic').value, WIND.qos, **quiet
        )
        self.pub_status = self.create_publisher(String, G.STATUS_TOPIC, G.STATUS_QOS(), **quiet)
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', RELIABLE, **quiet)
        ns = self.get_namespace().strip('/')
        self.status_prefix = f'{ns}/tether_sim' if ns else 'tether_sim'
        self.timer = self.create_timer(1.0 / gp('publish_rate_hz').value, self._on_timer)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.diag_timer = self.create_timer(
            DIAGNOSTICS_PERIOD_S, self._on_diagnostics_timer, clock=steady
        )
        self.get_logger().info(
            f'wind node: {desc}, {len(self.z_levels)} levels up to '
            f'{self.z_levels[-1]:g} m, {len(self.gusts)} gust(s)'
        )
        self.publish_profile()

    # ------------------------------------------------------------------ wind
    def now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _heights(self, gusts: Iterable[Gust]) -> np.ndarray:
        z = self.z_levels
        edges = []
        for g in gusts:
            for e in (g.band.z_min_m, g.band.z_max_m):
                if math.isfinite(e) and z[0] < e < z[-1]:
                    edges += [e - BAND_EDGE_M, e + BAND_EDGE_M]
        return np.unique(np.concatenate([z, edges])) if edges else z

    def _velocity(self, z: np.ndarray, gusts: tuple[Gust, ...], t: float) -> np.ndarray:
        pts = np.column_stack([np.zeros_like(z), np.zeros_like(z), z])
        field = GustyWind(self.base, gusts) if gusts else self.base
        return field.velocity(pts, t)

    def levels(self, t: float) -> np.ndarray:
        """Rows [z, u, v, w] of the profile at simulation time ``t``."""
        z = self._heights(self.gusts.values())
        return np.column_stack([z, self._velocity(z, tuple(self.gusts.values()), t)])

    def speed_bound(self, gusts: dict[str, Gust], t: float) -> tuple[float, float]:
        """An upper bound [m/s] of the profile's speed at every level from time ``t`` on,
        and the height [m] where it is reached.

        At each level: the mean wind's speed plus the largest sum of ``|amplitude|`` over
        the gusts that cover the level and can be on at one instant (their time supports
        overlap; the most overlapping instant is the start of one of them).
        """
        z = self._heights(gusts.values())
        pts = np.column_stack([np.zeros_like(z), np.zeros_like(z), z])
        base = np.linalg.norm(self.mean.velocity(pts, t), axis=1)
        if self.turbulence is not None:  # its largest fluctuation anywhere, any time
            base = base + self.turbulence.max_speed_m_s
        tot = base
        live = [g for g in gusts.values() if g.support()[1] >= t]
        if live:
            amp = np.array([abs(g.amplitude_m_s) for g in live])
            sup = np.array([g.support() for g in live], dtype=float)
            start, end = np.maximum(sup[:, 0], t), sup[:, 1]
            on = np.column_stack([g.band.mask(z) for g in live])  # (levels, gusts)
            overlap = (start[None, :] <= start[:, None]) & (start[:, None] <= end[None, :])
            sums = np.where(on, (on * amp) @ overlap.T, 0.0)  # [k, j]: at gust j's start
            tot = base + sums.max(axis=1)
        i = int(np.argmax(tot))
        return float(tot[i]), float(z[i])

    def _drop_finished(self, t: float) -> None:
        for gid, g in list(self.gusts.items()):
            if gid not in self.kept and g.support()[1] < t:
                del self.gusts[gid]
                self.finished += 1

    def _quarantine(self, t: float) -> int:
        """Drop every gust whose own wind fails or is not finite; report each."""
        z = self._heights(self.gusts.values())
        n = 0
        for gid, g in list(self.gusts.items()):
            try:
                u = GustyWind(CalmAir(), (g,)).velocity(
                    np.column_stack([np.zeros_like(z), np.zeros_like(z), z]), t
                )
                if np.isfinite(u).all():
                    continue
                why = 'non-finite wind'
            except Exception as e:  # noqa: BLE001 - any failure of one gust drops that gust
                why = f'{type(e).__name__}: {e}'
            del self.gusts[gid]
            self.kept.discard(gid)
            self.dropped += 1
            n += 1
            why = G.clip(why)
            self.last_error = f'gust {gid} dropped: {why}'
            self._last_error_wall = time.monotonic()
            self.get_logger().error(f'gust {gid} dropped at t = {t:.3f} s: {why}')
            self._publish_status(gid, False, f'dropped at t = {t:.3f} s: its wind failed: {why}')
        return n

    def publish_profile(self) -> None:
        t = self.now_s()
        self._drop_finished(t)
        try:
            lv = self.levels(t)
            if not np.isfinite(lv).all():
                raise FloatingPointError('non-finite value in the profile')
        except Exception:
            if not self._quarantine(t):
                raise  # the mean wind itself: an internal error (the caller reports it)
            lv = self.levels(t)
        self.pub.publish(M.wind_profile(lv))

    # ------------------------------------------------------------------ callbacks
    def _guard(self, where: str, fn: Callable[[], None]) -> None:
        """Run a callback body; an unexpected exception is reported, never raised."""
        try:
            fn()
        except Exception as e:  # noqa: BLE001 - no callback may stop the node
            self._internal_error(where, e)

    def _internal_error(self, where: str, e: BaseException, answer_id: str | None = None) -> None:
        self.internal_errors += 1
        text = G.clip(f'{type(e).__name__}: {e}')
        self.last_error = f'{where}: {text}'
        now = time.monotonic()
        self._last_error_wall = now
        self.get_logger().error(f'internal error in {where}: {text}')
        reason = f'internal error in {where}: {text}'
        try:
            if answer_id is not None:  # a command: its one answer
                self.rejected += 1
                self._publish_status(answer_id, False, reason)
            elif now - self._last_error_status >= ERROR_STATUS_PERIOD_S:
                self._last_error_status = now
                self._publish_status('', False, reason)
        except Exception as e2:  # noqa: BLE001 - reporting must not fail the callback either
            self.get_logger().error(f'cannot report it: {type(e2).__name__}: {G.clip(str(e2))}')

    def _on_timer(self) -> None:
        self._guard('profile timer', self.publish_profile)

    def _on_diagnostics_timer(self) -> None:
        self._guard('diagnostics timer', self.publish_diagnostics)

    def publish_diagnostics(self) -> None:
        now = time.monotonic()
        level, message = DiagnosticStatus.OK, 'running'
        if now - self._last_rate_wall < RECENT_S:
            level, message = DiagnosticStatus.WARN, 'rate limiting gust commands'
        if now - self._last_error_wall < RECENT_S:
            level, message = DiagnosticStatus.ERROR, G.clip(self.last_error)
        values = {
            'active_gusts': len(self.gusts),
            'commands': self.commands,
            'old_commands_ignored': self.history_ignored,
            'accepted': self.accepted,
            'rejected': self.rejected,
            'rate_limited': self.rate_limited,
            'finished_gusts_dropped': self.finished,
            'failed_gusts_dropped': self.dropped,
            'internal_errors': self.internal_errors,
            'last_error': G.clip(self.last_error),
            'max_wind_speed_m_s': self.max_wind,
            'max_command_rate_hz': self.rate_hz,
        }
        lvl = int.from_bytes(level, 'little') if isinstance(level, bytes) else int(level)
        self.pub_diag.publish(
            M.diagnostics(
                self.now_s(), [(lvl, f'{self.status_prefix}: wind node', message, values)]
            )
        )

    def _publish_status(self, gid: str, ok: bool, reason: str) -> None:
        st = G.GustStatus(
            id=gid, accepted=ok, reason=reason, t_sim=self.now_s(), active=tuple(self.gusts)
        )
        self.pub_status.publish(String(data=st.to_json()))

    def _answer(self, gid: str, ok: bool, reason: str = '') -> None:
        """The one answer to the command being handled."""
        self._answered = True
        if ok:
            self.accepted += 1
        else:
            self.rejected += 1
        self._publish_status(gid, ok, reason)
        # (rclpy forbids one logging call site with two severities.) Refusals are logged
        # at most once a second: a flood must not flood the log (every one is answered and
        # counted on /diagnostics), and an rclpy log call costs ~1 ms even when throttled.
        # Accepted gusts are bounded by the rate limit.
        if ok:
            self.get_logger().info(f'gust command {gid}: accepted')
            return
        now = time.monotonic()
        if now - self._last_refusal_log >= 1.0:
            self._last_refusal_log = now
            more = self.rejected - self._refusals_logged - 1
            self._refusals_logged = self.rejected
            self.get_logger().warn(
                f'gust command {gid}: rejected: {G.clip(reason)}'
                + (f' (and {more} more refused in the last second)' if more > 0 else '')
            )

    def _on_latched_command(self, msg: String, info: dict[str, Any]) -> None:
        if sent_before(info, self._started_ns):
            self.history_ignored += 1  # sent before this node started: not a command to it
            return
        self._on_command(msg, info)

    def _on_command(self, msg: String, info: dict[str, Any]) -> None:
        # (info required: rclpy passes it only to callbacks that cannot take one argument)
        if not self._dedupe.first(info, msg.data):
            return  # the other subscription delivered it
        self.commands += 1
        self._answered = False
        self._answer_id = ''
        try:
            self._handle_command(msg)
        except Exception as e:  # noqa: BLE001 - a bad command must never stop the node
            self._internal_error(
                'gust command', e, answer_id=None if self._answered else self._answer_id
            )

    def _take_token(self) -> bool:
        now = time.monotonic()
        self._tokens = min(
            float(self.burst), self._tokens + (now - self._tokens_wall) * self.rate_hz
        )
        self._tokens_wall = now
        if self._tokens >= 1.0:
            self._tokens -= 1.0
            return True
        self._last_rate_wall = now
        return False

    def _handle_command(self, msg: String) -> None:
        try:
            cmd = G.GustCommand.from_json(msg.data)
        except G.GustSchemaError as e:
            self._answer(e.id, False, str(e))
            return
        self._answer_id = cmd.id
        if not self._take_token():
            self.rate_limited += 1
            self._answer(
                cmd.id,
                False,
                f'rate limit: more than {self.rate_hz:g} commands/s (bursts of '
                f'{self.burst}); send it again later',
            )
            return
        if cmd.action == 'cancel_all':
            self.gusts.clear()
            self.kept.clear()
            self._answer(cmd.id, True)
        elif cmd.action == 'cancel':
            if cmd.id in self.gusts:
                del self.gusts[cmd.id]
                self.kept.discard(cmd.id)
                self._answer(cmd.id, True)
            else:
                self._answer(cmd.id, False, f'no active gust with id {cmd.id!r}')
                return
        else:
            if not self._add(cmd):
                return
        self._guard('profile', self.publish_profile)

    def _add(self, cmd: G.GustCommand) -> bool:
        if cmd.id in self.gusts:
            self._answer(cmd.id, False, f'a gust with id {cmd.id!r} is already active')
            return False
        now = self.now_s()
        self._drop_finished(now)
        if len(self.gusts) >= G.MAX_ACTIVE_GUSTS:
            self._answer(
                cmd.id,
                False,
                f'too many active gusts ({len(self.gusts)}, the limit is '
                f'{G.MAX_ACTIVE_GUSTS}): cancel one or wait for one to end',
            )
            return False
        try:
            gp = parse_gust(dict(cmd.gust), 'gust')
        except ScenarioError as e:
            self._answer(cmd.id, False, str(e))
            return False
        shift = now if cmd.time_reference == 'relative' else 0.0
        g = build_gust(gp, shift)
        end = g.support()[1]
        if end < now:
            self._answer(
                cmd.id,
                False,
                f'the gust is over: it ends at t = {end:g} s, the simulation time is {now:.3f} s',
            )
            return False
        bound, z_at = self.speed_bound({**self.gusts, cmd.id: g}, now)
        if bound > self.max_wind:
            self._answer(
                cmd.id,
                False,
                f'with the mean wind and the active gusts the profile could reach '
                f'{bound:.1f} m/s at z = {z_at:g} m, above max_wind_speed_m_s = '
                f'{self.max_wind:g} m/s, the limit the simulator enforces',
            )
            return False
        self.gusts[cmd.id] = g
        self._answer(cmd.id, True)
        return True


def main(args: list[str] | None = None) -> int:
    return spin_node(WindNode, 'wind_node', args)


if __name__ == '__main__':
    sys.exit(main())
