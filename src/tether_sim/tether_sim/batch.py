"""The batch run behind ``tether-sim run`` and ``tether-sim static``.

A :class:`~tether_sim.simulation.Simulation` stepped as fast as it goes, with streaming
statistics (constant memory whatever the run length), ``summary.json``, a streamed
``timeseries.csv`` and optional sinks (an MCAP recorder, a rerun view) that see the same
instants. Derived quantities come from :mod:`tether_sim.outputs`. This module imports no
ROS, rerun or mcap module itself; the sinks that do are imported only when asked for.
"""

from __future__ import annotations

import csv
import json
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Protocol, TextIO

import numpy as np
from numba import njit

from . import __version__
from . import outputs as _outputs
from .outputs import (
    LOAD_EXTREMES_SIZE,
    anchor_axial_force,
    anchor_tension,
    anchor_tension_angle,
    axial_component,
    balloon_reference,
    drum_tension,
    load_extremes,
    paper_axes,
    paper_displacement,
    top_tension,
)
from .physics import rotations as _rotations
from .physics import system as _system
from .physics.errors import SimulationError
from .physics.jit_cache import flush_if_sources_changed
from .physics.statics import solve_static
from .physics.system import Snapshot, System, paper_angles_deg
from .physics.wind import CalmAir
from .scenario import Scenario, to_dict
from .simulation import Simulation, build_system

PROGRESS_PERIOD_S = 5.0  # wall seconds between progress lines


class Sink(Protocol):
    """Something a batch run feeds every output instant (every ``solver.output_every``
    steps, and the first and last): :class:`tether_sim.recording.RunRecorder`,
    :class:`tether_sim.viz.ViewSink`."""

    def record(
        self, sim: Simulation, sn: Snapshot, real_time_factor: float | None = None
    ) -> None: ...

    def close(self) -> None: ...

    def report(self, wall_s: float) -> tuple[str, dict[str, Any]] | None:
        """A (key, entry) for ``summary.json`` after :meth:`close`, or None."""
        ...


class Interrupted(Exception):
    """SIGINT/SIGTERM stopped a batch run; its outputs were finalised."""


class UsageError(ValueError):
    """A command-line choice that cannot work (says why); nothing was run or written."""


RERUN_MODES = ('spawn', 'connect', 'serve')


def check_new_file(path: Path, what: str, force: bool) -> None:
    """``path`` can be written as a new file (or overwritten, with ``force``)."""
    if path.is_dir():
        raise UsageError(f'{what} {path} is a directory')
    if path.exists() and not force:
        raise UsageError(f'{what} {path} exists; pass --force to overwrite it')
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UsageError(f'{what} {path}: cannot create its directory ({e.strerror})') from None
    if not os.access(path.parent, os.W_OK):
        raise UsageError(f'{what} {path}: its directory is not writable')


def check_outputs(
    sc: Scenario,
    duration_s: float | None,
    out_dir: Path,
    record: Path | None = None,
    rerun: str | None = None,
    force: bool = False,
) -> float:
    """Check a batch run's choices before anything runs; returns the duration [s].

    The duration must be finite and at least one step; the output directory creatable and
    writable; ``record`` (and a ``rerun`` file, which must end in ``.rrd``) new unless
    ``force``. Raises :class:`UsageError` naming the problem.
    """
    dur = sc.duration_s if duration_s is None else float(duration_s)
    if not math.isfinite(dur) or dur < sc.solver.dt_s:
        raise UsageError(
            f'--duration must be finite and at least one step ({sc.solver.dt_s:g} s), got {dur:g}'
        )
    if out_dir.exists() and not out_dir.is_dir():
        raise UsageError(f'--out {out_dir} is a file, not a directory')
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UsageError(f'--out {out_dir}: cannot create it ({e.strerror})') from None
    if not os.access(out_dir, os.W_OK):
        raise UsageError(f'--out {out_dir} is not writable')
    if record is not None:
        check_new_file(Path(record), '--record', force)
    check_rerun_target(rerun, force)
    return dur


def check_rerun_target(rerun: str | None, force: bool) -> None:
    """``--rerun`` is a mode (spawn, connect, serve) or a new ``FILE.rrd``."""
    if rerun is not None and rerun not in RERUN_MODES:
        if not rerun.endswith('.rrd'):
            raise UsageError(
                f'--rerun takes {", ".join(RERUN_MODES)} or a FILE.rrd, got {rerun!r}'
            )
        check_new_file(Path(rerun), '--rerun', force)


# ------------------------------------------------------------------------------------------
# The accumulator of :class:`RunStats`: for each streamed statistic ``[n, total, lo, hi]``,
# for each range ``[lo, hi]``, then the steps over the tensile limit and the largest
# tension of the last instant added.
STAT_NAMES = ('x', 'y', 'pitch', 'yaw', 'roll', 'anchor', 'anchor_axial', 'altitude')
RANGE_NAMES = ('axial', 'shear', 'torque_x', 'torque_y', 'torque_z', 'bridle')
_RANGES = 4 * len(STAT_NAMES)
_OVER = _RANGES + 2 * len(RANGE_NAMES)
_LAST = _OVER + 1
ACC_SIZE = _LAST + 1


def _new_accumulator() -> np.ndarray:
    acc = np.zeros(ACC_SIZE)
    for i in range(len(STAT_NAMES)):
        acc[4 * i + 2], acc[4 * i + 3] = math.inf, -math.inf
    for i in range(len(RANGE_NAMES)):
        acc[_RANGES + 2 * i], acc[_RANGES + 2 * i + 1] = math.inf, -math.inf
    return acc


@njit(cache=True, inline='always')
def _add_value(acc: np.ndarray, i: int, a: float) -> None:
    acc[4 * i] += 1.0
    acc[4 * i + 1] += a
    acc[4 * i + 2] = min(acc[4 * i + 2], a)
    acc[4 * i + 3] = max(acc[4 * i + 3], a)


@njit(cache=True, inline='always')
def _add_range(acc: np.ndarray, i: int, lo: float, hi: float) -> None:
    k = _RANGES + 2 * i
    acc[k] = min(acc[k], lo)
    acc[k + 1] = max(acc[k + 1], hi)


@njit(cache=True)
def _accumulate(
    acc: np.ndarray,
    ext: np.ndarray,
    jf: np.ndarray,
    jt: np.ndarray,
    bt: np.ndarray,
    q0: np.ndarray,
    balloon: bool,
    rn: np.ndarray,
    qn: np.ndarray,
    ref: np.ndarray,
    limit: float,
) -> None:
    """Add one instant to ``acc``: the joint loads ``jf``, ``jt`` and line tensions ``bt``
    (``ext`` a work array for their ranges), the first segment's quaternion ``q0`` and,
    with ``balloon``, the balloon's position ``rn`` and quaternion ``qn`` against the
    calm-air reference ``ref``. One compiled pass per step (a batch run calls it at every
    step), with the definitions of :mod:`tether_sim.outputs`."""
    load_extremes(jf, jt, bt, ext)
    for i in range(5):  # axial, shear, torque x, y, z
        _add_range(acc, i, ext[2 * i], ext[2 * i + 1])
    _add_value(acc, 5, anchor_tension(jf[0]))
    acc[_LAST] = ext[10]
    if ext[10] > limit:
        acc[_OVER] += 1.0
    _add_value(acc, 6, axial_component(jf[0], q0))
    if balloon:
        if bt.shape[0] > 0:
            _add_range(acc, 5, ext[11], ext[12])
        x, y = paper_displacement(rn, ref)
        pitch, yaw, roll = paper_angles_deg(qn)
        _add_value(acc, 0, x)
        _add_value(acc, 1, y)
        _add_value(acc, 2, pitch)
        _add_value(acc, 3, yaw)
        _add_value(acc, 4, roll)
        _add_value(acc, 7, rn[2])


# numba keys the cached _accumulate on this file alone, yet compiles the definitions of
# outputs.py and of the physics' system.py and rotations.py into it (physics/jit_cache.py)
flush_if_sources_changed([sys.modules[__name__], _outputs, _system, _rotations])


class Stat:
    """Minimum, maximum, largest magnitude and mean of a streamed series: a view of one
    statistic of a :class:`RunStats` accumulator."""

    __slots__ = ('_acc', '_i')

    def __init__(self, acc: np.ndarray, index: int) -> None:
        self._acc, self._i = acc, 4 * index

    @property
    def n(self) -> int:
        return int(self._acc[self._i])

    @property
    def total(self) -> float:
        return float(self._acc[self._i + 1])

    @property
    def lo(self) -> float:
        return float(self._acc[self._i + 2])

    @property
    def hi(self) -> float:
        return float(self._acc[self._i + 3])

    @property
    def mean(self) -> float | None:
        return self.total / self.n if self.n else None

    @property
    def max_abs(self) -> float | None:
        return max(abs(self.lo), abs(self.hi)) if self.n else None

    def pair(self) -> list[float]:
        return [self.lo, self.hi]


class Extremes:
    """Minimum and maximum of a streamed series of arrays (the quantities of which a run
    reports only the range): a view of one range of a :class:`RunStats` accumulator."""

    __slots__ = ('_acc', '_i')

    def __init__(self, acc: np.ndarray, index: int) -> None:
        self._acc, self._i = acc, _RANGES + 2 * index

    @property
    def lo(self) -> float:
        return float(self._acc[self._i])

    @property
    def hi(self) -> float:
        return float(self._acc[self._i + 1])

    @property
    def max_abs(self) -> float | None:
        return max(abs(self.lo), abs(self.hi)) if self.lo <= self.hi else None

    def pair(self) -> list[float]:
        return [self.lo, self.hi]


class RunStats:
    """Statistics over every accepted step of a batch run, in constant memory.

    :meth:`add` takes a :class:`Snapshot` (an output instant); :meth:`add_state` the same
    numbers from the simulation's state without building one (every other step). Both
    feed one compiled accumulator (:func:`_accumulate`), so they agree to the last bit.
    """

    def __init__(self) -> None:
        self._acc = _new_accumulator()
        for i, name in enumerate(STAT_NAMES):
            setattr(self, name, Stat(self._acc, i))
        for i, name in enumerate(RANGE_NAMES):
            setattr(self, name, Extremes(self._acc, i))
        self.x: Stat
        self.y: Stat
        self.pitch: Stat
        self.yaw: Stat
        self.roll: Stat
        self.anchor: Stat
        self.anchor_axial: Stat
        self.altitude: Stat
        self.axial: Extremes
        self.shear: Extremes
        self.torque_x: Extremes
        self.torque_y: Extremes
        self.torque_z: Extremes
        self.bridle: Extremes
        self._ext = np.empty(LOAD_EXTREMES_SIZE)
        self._none3 = np.zeros(3)
        self._none4 = np.array([1.0, 0.0, 0.0, 0.0])

    @property
    def over_limit_steps(self) -> int:
        """Instants whose largest joint tension exceeded the limit."""
        return int(self._acc[_OVER])

    @property
    def last_max_tension(self) -> float:
        """Largest joint tension [N] of the last instant added."""
        return float(self._acc[_LAST])

    def add(self, sn: Snapshot, ref: np.ndarray | None, limit: float) -> None:
        """Add one instant; ``ref`` is the balloon's calm-air position, ``limit`` [N] the
        tensile limit that counts ``over_limit_steps``."""
        balloon = sn.balloon_position is not None and ref is not None
        _accumulate(
            self._acc,
            self._ext,
            sn.joint_force,
            sn.joint_torque,
            sn.bridle_tension,
            sn.segment_quaternions[0],
            balloon,
            sn.balloon_position if balloon else self._none3,
            sn.balloon_quaternion if balloon else self._none4,
            ref if balloon else self._none3,
            limit,
        )

    def add_state(self, sim: Simulation, ref: np.ndarray | None, limit: float) -> None:
        """:meth:`add` of ``sim.snapshot()``, with the same numbers, from the state alone."""
        system = sim.system
        state = sim.state
        jf, jt, bt = system.joint_loads(state)
        has_balloon = system.has_balloon
        balloon = has_balloon and ref is not None
        n = system.n_seg
        _accumulate(
            self._acc,
            self._ext,
            jf,
            jt,
            bt if has_balloon else bt[:0],
            state.q[0],
            balloon,
            state.r[n] if balloon else self._none3,
            state.q[n] if balloon else self._none4,
            ref if balloon else self._none3,
            limit,
        )


WINCH_COLUMNS = ['paid_out_m', 'line_speed_m_s', 'drum_tension_n', 'n_segments']


def _csv_header(has_balloon: bool, winch: bool = False) -> list[str]:
    cols = ['t_s']
    if has_balloon:
        cols += [
            'balloon_x_m',
            'balloon_y_m',
            'balloon_z_m',
            'disp_x_m',
            'disp_y_m',
            'pitch_deg',
            'yaw_deg',
            'roll_deg',
            'vx_m_s',
            'vy_m_s',
            'vz_m_s',
            'alpha_deg',
            'airspeed_m_s',
            'bridle_tension_max_n',
            'bridle_tension_min_n',
        ]
    else:
        cols += ['tip_x_m', 'tip_y_m', 'tip_z_m']
    cols += [
        'anchor_tension_n',
        'anchor_axial_force_n',
        'anchor_angle_deg',
        'axial_tension_max_n',
        'axial_tension_min_n',
        'top_tension_n',
        'newton_iters',
    ]
    return cols + (WINCH_COLUMNS if winch else [])


def _csv_row(sim: Simulation, sn: Snapshot, ref: np.ndarray | None, iters: int) -> list[Any]:
    row: list[Any] = [round(sn.t, 6)]
    axes = paper_axes(sn, ref)
    if axes is not None:
        assert sn.balloon_position is not None and sn.balloon_velocity is not None
        assert sn.aero is not None
        row += [
            *sn.balloon_position,
            *axes,
            *sn.balloon_velocity,
            sn.aero[0],
            sn.aero[2],
            sn.bridle_tension.max(),
            sn.bridle_tension.min(),
        ]
    else:
        row += list(sim.system.top_point(sim.state))
    ta, ang = anchor_tension_angle(sn.anchor_force)
    row += [
        ta,
        anchor_axial_force(sn),
        ang,
        sn.axial_tension.max(),
        sn.axial_tension.min(),
        top_tension(sn, sim.system),
        iters,
    ]
    if sim.winch is not None:
        w = sim.winch.winch
        row += [w.paid_out, w.speed, drum_tension(sn), sim.system.n_seg]
    return [f'{v:.6g}' if isinstance(v, float | np.floating) else v for v in row]


# ------------------------------------------------------------------------------------------
def open_sinks(
    sim: Simulation, record: Path | None = None, rerun: str | None = None
) -> list[Sink]:
    """The optional sinks of a batch run: an MCAP recorder (``record``), a rerun view
    (``rerun``: 'spawn', 'connect' or an ``.rrd`` path). Imported only when asked for."""
    sinks: list[Sink] = []
    try:
        if record is not None:
            from .recording import RunRecorder

            sinks.append(RunRecorder(record, sim))
        if rerun is not None:
            from .viz import ViewSink

            sinks.append(ViewSink(sim, rerun))
    except Exception as e:  # noqa: BLE001 - no display, a viewer that will not start ...
        for sink in sinks:
            sink.close()
        what = '--rerun' if record is None or sinks else '--record'
        raise UsageError(f'{what}: {type(e).__name__}: {e}') from None
    return sinks


def run_batch(
    sc: Scenario,
    out_dir: Path,
    duration_s: float | None = None,
    progress: TextIO | None = sys.stderr,
    on_step: Callable[[Simulation], None] | None = None,
    record: Path | None = None,
    rerun: str | None = None,
) -> dict[str, Any]:
    """Run ``sc`` for ``duration_s`` (default: the scenario's) and write the outputs.

    Writes ``out_dir/summary.json``, ``out_dir/timeseries.csv`` and ``out_dir/scenario.json``
    (the exact validated scenario); with ``record`` also an MCAP file of the run's topics
    (:mod:`tether_sim.recording`), with ``rerun`` ('spawn', 'connect' or an ``.rrd`` path)
    a rerun view; both every ``solver.output_every`` steps. Returns the summary. On a
    :class:`SimulationError`, SIGINT or SIGTERM the outputs so far are still written and
    finalised (``"error"`` in the summary), then it raises (:class:`Interrupted` for a
    signal).
    """
    from .signals import stop_requests

    # from the start: a signal during the initial static solve stops the run cleanly too
    with stop_requests() as stop:
        out_dir.mkdir(parents=True, exist_ok=True)
        dur = sc.duration_s if duration_s is None else duration_s
        (out_dir / 'scenario.json').write_text(json.dumps(to_dict(sc), indent=2))
        t_wall0 = time.perf_counter()
        sim = Simulation(sc)
        t_init = time.perf_counter() - t_wall0
        sinks = open_sinks(sim, record, rerun)
        return _run_batch(sc, out_dir, dur, progress, on_step, sim, t_init, sinks, stop)


def _run_batch(
    sc: Scenario,
    out_dir: Path,
    dur: float,
    progress: TextIO | None,
    on_step: Callable[[Simulation], None] | None,
    sim: Simulation,
    t_init: float,
    sinks: Sequence[Sink],
    stop: list[int],
) -> dict[str, Any]:
    n_steps = int(round(dur / sc.solver.dt_s))
    ref = balloon_reference(sim)
    stats = RunStats()
    limit = sc.system.tether.tensile_limit_n
    error: str | None = None
    t_loop0 = time.perf_counter()
    last_report = t_loop0
    warned = False
    with (out_dir / 'timeseries.csv').open('w', newline='') as fh:
        wr = csv.writer(fh)
        wr.writerow(_csv_header(sim.system.has_balloon, sim.winch is not None))
        sn = sim.snapshot()
        stats.add(sn, ref, limit)
        wr.writerow(_csv_row(sim, sn, ref, 0))
        for sink in sinks:
            sink.record(sim, sn)
        interrupted = False
        try:
            for k in range(1, n_steps + 1):
                if stop:
                    raise KeyboardInterrupt
                info = sim.step()
                output = k % sc.solver.output_every == 0 or k == n_steps
                over = stats.over_limit_steps
                if output:
                    sn = sim.snapshot()
                    stats.add(sn, ref, limit)
                else:  # the same statistics without a snapshot
                    stats.add_state(sim, ref, limit)
                if stats.over_limit_steps > over and not warned:
                    warned = True
                    sys.stderr.write(
                        f'tether-sim: warning: at t = {sim.t:.2f} s the tether tension '
                        f'{stats.last_max_tension:.0f} N exceeds its tensile limit '
                        f'{limit:.0f} N\n'
                    )
                if on_step is not None:
                    on_step(sim)
                if output:
                    wr.writerow(_csv_row(sim, sn, ref, info.newton_iters))
                    rtf = sim.t / max(1e-9, time.perf_counter() - t_loop0)
                    for sink in sinks:
                        sink.record(sim, sn, rtf)
                now = time.perf_counter()
                if progress is not None and now - last_report > PROGRESS_PERIOD_S:
                    last_report = now
                    rtf = sim.t / (now - t_loop0)
                    progress.write(
                        f'  t = {sim.t:7.2f} / {dur:g} s  ({100 * k / n_steps:5.1f} %)'
                        f'  {rtf:5.1f}x real time\n'
                    )
                    progress.flush()
        except SimulationError as e:
            error = str(e)
        except KeyboardInterrupt:
            interrupted = True
            error = f'interrupted at t = {sim.t:.3f} s'
        finally:
            for sink in sinks:
                sink.close()
    wall = time.perf_counter() - t_loop0
    if stats.over_limit_steps:
        sys.stderr.write(
            f'tether-sim: warning: the tension exceeded the {limit:.0f} N tensile limit for '
            f'{stats.over_limit_steps * sc.solver.dt_s:.2f} s ({stats.over_limit_steps} '
            f'steps; max {stats.axial.hi:.0f} N)\n'
        )
    summary = _summary(sc, sim, stats, dur, wall, t_init, error)
    for sink in sinks:
        entry = sink.report(wall)
        if entry is not None:
            summary[entry[0]] = entry[1]
    (out_dir / 'summary.json').write_text(json.dumps(summary, indent=2))
    if interrupted:
        raise Interrupted(error)
    if error is not None:
        raise SimulationError(sim.t, 'batch run', error)
    return summary


def _summary(
    sc: Scenario,
    sim: Simulation,
    st: RunStats,
    dur: float,
    wall: float,
    t_init: float,
    error: str | None,
) -> dict[str, Any]:
    c = sim.integrator.counters
    out: dict[str, Any] = {
        'scenario': sc.name,
        'scenario_file': sc.source,
        'software_version': __version__,
        'n_segments': sc.system.tether.n_segments,
        'joint': sc.system.tether.joint,
        'dt_s': sc.solver.dt_s,
        'duration_s': sim.t,
        'requested_duration_s': dur,
        'initial_state': sc.initial_state,
        'init_wall_s': t_init,
        'wall_s': wall,
        'real_time_factor': sim.t / wall if wall > 0 else None,
        'balloon': None,
        'tether': {
            'max_axial_tension_n': st.axial.hi,
            'min_axial_tension_n': st.axial.lo,
            'max_anchor_tension_n': st.anchor.hi,
            'mean_anchor_tension_n': st.anchor.mean,
            'anchor_axial_force_range_n': st.anchor_axial.pair(),
            'bushing_axial_force_range_n': st.axial.pair(),
            'bushing_shear_force_max_n': st.shear.hi,
            'bushing_torque_x_range_nm': st.torque_x.pair(),
            'bushing_torque_y_range_nm': st.torque_y.pair(),
            'bushing_torque_z_range_nm': st.torque_z.pair(),
            'tensile_limit_n': sc.system.tether.tensile_limit_n,
            'steps_over_tensile_limit': st.over_limit_steps,
            'time_over_tensile_limit_s': st.over_limit_steps * sc.solver.dt_s,
        },
        'solver': {
            'steps': c.steps,
            'residual_evaluations': c.nfev,
            'jacobians': c.njev,
            'newton_iterations': c.newton_iters,
            'rejected_attempts': c.rejected,
            'aero_fit_out_of_range_steps': c.aero_out_of_range,
        },
        'error': error,
        'notes': (
            'balloon X = downwind displacement, Y = descent below the calm-air '
            'equilibrium height (m); pitch nose-up positive, yaw about the vertical, '
            "roll about the paper's X axis (nose to tail) (deg); joint torques in the "
            'joint frame: x/y bending, z torsion; axial force excludes the anchor '
            'joint; anchor tension is the magnitude of the anchor force, anchor axial '
            'force its signed part along the cable (negative = compression)'
        ),
    }
    if sim.winch is not None:
        out['winch'] = winch_summary(sim)
    if st.x.n:
        out['balloon'] = {
            'x_disp_max_m': st.x.hi,
            'x_disp_mean_m': st.x.mean,
            'y_disp_max_m': st.y.hi,
            'y_disp_mean_m': st.y.mean,
            'pitch_min_deg': st.pitch.lo,
            'pitch_max_deg': st.pitch.hi,
            'pitch_mean_deg': st.pitch.mean,
            'yaw_max_abs_deg': st.yaw.max_abs,
            'yaw_range_deg': st.yaw.pair(),
            'yaw_mean_deg': st.yaw.mean,
            'roll_max_abs_deg': st.roll.max_abs,
            'roll_mean_deg': st.roll.mean,
            'roll_range_deg': st.roll.pair(),
            'altitude_min_m': st.altitude.lo,
            'bridle_tension_range_n': st.bridle.pair(),
        }
    return out


def winch_summary(sim: Simulation) -> dict[str, Any]:
    """The winch's part of ``summary.json``: lengths, work, mass bookkeeping, events."""
    wd = sim.winch
    assert wd is not None
    w = wd.winch
    return {
        'initial_length_m': sim.scenario.system.tether.length_m,
        'paid_out_m': w.paid_out,
        'line_speed_m_s': w.speed,
        'drum_tension_n': w.tension,
        'n_segments': sim.system.n_seg,
        'remeshes': wd.remeshes,
        'winch_work_j': w.work_j,
        'airborne_mass_kg': sim.system.airborne_mass(),
        'drum_mass_kg': wd.drum_mass(),
        'brake': w.brake,
        'events': [{'t_s': e.t, 'kind': e.kind, 'message': e.message} for e in w.events],
    }


def static_report(sc: Scenario) -> dict[str, Any]:
    """Static equilibrium under the scenario's wind at t = 0, as plain data."""
    system = build_system(sc)
    calm = System(sc.system, CalmAir())
    ref = solve_static(calm, system.straight_state())
    res = solve_static(system, ref.state) if not isinstance(system.wind, CalmAir) else ref
    sn = system.snapshot(res.state, 0.0)
    ta, ang = anchor_tension_angle(sn.anchor_force)
    out: dict[str, Any] = {
        'scenario': sc.name,
        'anchor_tension_n': ta,
        'anchor_angle_from_vertical_deg': ang,
        'anchor_force_n': sn.anchor_force.tolist(),
        'anchor_axial_force_n': anchor_axial_force(sn),
        'max_axial_tension_n': float(sn.axial_tension.max()),
        'top_tension_n': top_tension(sn, system),
        'residual_force_n': res.max_force_residual_n,
        'pseudo_steps': res.pseudo_steps,
    }
    rb = ref.state.r[system.n_seg] if system.has_balloon else None
    axes = paper_axes(sn, rb)
    if axes is not None:
        assert sn.balloon_position is not None and sn.aero is not None
        out['balloon'] = {
            'position_m': sn.balloon_position.tolist(),
            'x_disp_m': float(axes[0]),
            'y_disp_m': float(axes[1]),
            'quaternion_wxyz': sn.balloon_quaternion.tolist()
            if sn.balloon_quaternion is not None
            else None,
            'pitch_deg': float(axes[2]),
            'yaw_deg': float(axes[3]),
            'roll_deg': float(axes[4]),
            'angle_of_attack_deg': float(sn.aero[0]),
            'bridle_tension_n': sn.bridle_tension.tolist(),
        }
    else:
        out['tip_position_m'] = system.top_point(res.state).tolist()
    return out
