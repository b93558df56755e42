"""RerunView: what it logs, read back from the ``.rrd`` with rerun's own reader.

Headless: 'save' mode into tmp_path; the spawn/connect/serve tests start no window (the
spawned "viewer" is the rerun binary in its ``--save`` mode: a gRPC server that writes what
it receives to a file) and check that every server listens on 127.0.0.1 only.
"""

from __future__ import annotations

import math
import signal
import socket
import subprocess
import sys
import time
import warnings
from collections import defaultdict
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr
from rerun.chunk import RrdReader
from rerun.error_utils import RerunWarning

from tether_msgs_bridge.rerun_view import (
    OVER_LIMIT_COLOR,
    TENSILE_LIMIT_N,
    RerunView,
    VizFrame,
    tension_colors,
    viewer_command,
)

# A rerun logging error is a RerunWarning (rerun's strict mode is off): fail on it.
pytestmark = pytest.mark.filterwarnings('error::rerun.error_utils.RerunWarning')

N_FRAMES = 20
N_POINTS = 41
# Frame k is simulation step FIRST_STEP + k of 0.01 s, at t = step * 0.01 as a simulator
# computes it. Its stamp must be exactly step * 10 ms in ns: several of these t (2.05 s,
# 2.07 s, ...) become 2049999999 ns and so on if the seconds are truncated, not rounded.
FIRST_STEP = 200
STEP_S = 0.01
STEP_NS = 10_000_000
OVER = (255 << 24) | 255  # OVER_LIMIT_COLOR (255, 0, 0, 255) packed as 0xRRGGBBAA
ANCHOR = np.array([0.0, 0.0, 0.0])
WIND_MAST_OFFSET_M = 80.0  # RerunView's default


def _axis_angle_wxyz(axis: np.ndarray, angle: float) -> np.ndarray:
    a = axis / np.linalg.norm(axis)
    return np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * a])


def stamp(k: int) -> int:
    """sim_time [ns] of frame k."""
    return (FIRST_STEP + k) * STEP_NS


def make_frame(k: int) -> VizFrame:
    """Frame k: a cable that moves and tightens (its top goes over 13.8 kN from k = 12 on:
    9000 + 3000 s + 200 k > 13800 at s = 1), a balloon turning about a skew axis, a wind
    profile that gusts from k = 10, the real-time factor only on odd frames."""
    t = (FIRST_STEP + k) * STEP_S
    s = np.linspace(0.0, 1.0, N_POINTS)
    pts = np.stack(
        [200.0 * s**1.5 + k, 3.0 * np.sin(math.pi * s) * k / N_FRAMES, 560.0 * s], axis=1
    )
    tension = 9000.0 + 3000.0 * s + 200.0 * k
    top = pts[-1]
    balloon = top + np.array([2.0, 0.5 * k, 18.0])
    attach = balloon + np.array([[4.0, 0.0, -5.0], [-4.0, 0.0, -5.0], [0.0, 3.0, -5.0]])
    z = np.array([2.0, 100.0, 300.0, 600.0])
    gust = 1.5 if k >= 10 else 1.0
    wind = np.stack([z, gust * 2.5 * np.log(z / 0.01), 0.1 * z / 600, np.zeros(4)], axis=1)
    return VizFrame(
        t=t,
        cable_points=pts,
        cable_tension=tension,
        bridle_lines=np.stack([np.broadcast_to(top, (3, 3)), attach], axis=1),
        balloon_position=balloon,
        balloon_quaternion=_axis_angle_wxyz(np.array([1.0, 2.0, 3.0]), 0.2 * k + 0.1),
        wind_levels=wind,
        anchor_force=np.array([2500.0 + k, -10.0, -tension[0]]),
        balloon_force=np.array([-2500.0, 0.0, -tension[-1] - k]),
        x_disp_m=1.5 * k,
        y_disp_m=0.1 * k * k,
        pitch_deg=2.0 * math.sin(k),
        yaw_deg=-0.5 * k,
        roll_deg=0.25 * math.cos(k),
        anchor_tension_n=float(tension[0]),
        max_tension_n=float(tension.max()),
        real_time_factor=1.0 + 0.01 * k if k % 2 else None,
    )


FRAMES = [make_frame(k) for k in range(N_FRAMES)]


# -- reading an .rrd back -------------------------------------------------------------------
@dataclass
class Recording:
    """An .rrd's recording store, by entity path (without the leading '/')."""

    #: entity -> component ('Archetype:field') -> value of the static row.
    static: dict[str, dict[str, Any]] = field(default_factory=lambda: defaultdict(dict))
    #: entity -> sim_time [ns] -> component -> value.
    temporal: dict[str, dict[int, dict[str, Any]]] = field(
        default_factory=lambda: defaultdict(lambda: defaultdict(dict))
    )

    @property
    def entities(self) -> set[str]:
        return set(self.static) | set(self.temporal)

    def at(self, entity: str, k: int) -> dict[str, Any]:
        """Components of ``entity`` logged at frame k's sim_time."""
        return self.temporal[entity][stamp(k)]


def read_rrd(path: Path, footer: bool = True) -> Recording:
    """Every chunk of the file's first recording, through ``rerun.chunk.RrdReader``."""
    with warnings.catch_warnings():
        if not footer:  # the CLI's --save writes no footer: the reader warns and scans
            warnings.simplefilter('ignore', RerunWarning)
        chunks = RrdReader(path).stream().to_chunks()
    rec = Recording()
    for chunk in chunks:
        entity = chunk.entity_path.lstrip('/')
        rb = chunk.to_record_batch()
        components = [n for n in rb.schema.names if ':' in n]
        if chunk.is_static:
            for c in components:
                rec.static[entity][c] = rb.column(c)[rb.num_rows - 1].as_py()
            continue
        assert 'sim_time' in rb.schema.names, entity
        stamps = rb.column('sim_time').cast(pa.int64()).to_pylist()
        for i, ns in enumerate(stamps):
            for c in components:
                value = rb.column(c)[i].as_py()
                if value is not None:
                    rec.temporal[entity][ns][c] = value
    return rec


HULL = (16.645, 5.0, 5.0)  # hull semi-axes [m] given to the view


def record(path: Path, frames: list[VizFrame] = FRAMES, **options: Any) -> None:
    options.setdefault('hull_semi_axes_m', HULL)
    with RerunView('test_rerun_view', 'save', path=path, **options) as view:
        view.log_static(anchor=ANCHOR, ground_half_size_m=300.0)
        for f in frames:
            view.log(f)


@pytest.fixture(
    scope='module',
    params=[60.0, 1e-9, 0.0],
    ids=['series-buffered-to-close', 'series-sent-each-frame', 'series-logged'],
)
def saved(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> tuple[Path, Recording]:
    """One recording of FRAMES for each way of sending the scalar plots (series_flush_s)."""
    path = tmp_path_factory.mktemp('rrd') / 'run.rrd'
    record(path, series_flush_s=request.param)
    return path, read_rrd(path)


# -- the saved file --------------------------------------------------------------------------
def test_all_entities_are_logged(saved: tuple[Path, Recording]) -> None:
    _, rec = saved
    expected = {
        'world',
        'world/ground',
        'world/anchor',
        'world/tether/cable',
        'world/tether/bridle',
        'world/balloon',
        'world/balloon/hull',
        'world/balloon/axes',
        'world/wind',
        'world/forces/anchor',
        'world/forces/balloon',
        'plots/balloon/x_disp',
        'plots/balloon/y_disp',
        'plots/attitude/pitch',
        'plots/attitude/yaw',
        'plots/attitude/roll',
        'plots/tension/anchor',
        'plots/tension/max',
        'plots/tension/limit',
        'plots/performance/real_time_factor',
    }
    assert expected <= rec.entities
    for entity in (
        'world/tether/cable',
        'world/tether/bridle',
        'world/balloon',
        'world/forces/anchor',
        'world/forces/balloon',
        'plots/tension/max',
    ):
        assert sorted(rec.temporal[entity]) == [stamp(k) for k in range(N_FRAMES)], entity


def test_static_geometry_is_static(saved: tuple[Path, Recording]) -> None:
    _, rec = saved
    for entity in ('world', 'world/ground', 'world/anchor', 'world/balloon/hull'):
        assert entity in rec.static and entity not in rec.temporal, entity
    np.testing.assert_allclose(rec.static['world/anchor']['Points3D:positions'], [ANCHOR])
    # the hull is drawn with the semi-axes it was given
    np.testing.assert_allclose(
        rec.static['world/balloon/hull']['Ellipsoids3D:half_sizes'], [list(HULL)], rtol=1e-6
    )
    # Ground plate: 300 m half side, top face at the anchor's height.
    ground = rec.static['world/ground']
    half, center = ground['Boxes3D:half_sizes'][0], ground['Boxes3D:centers'][0]
    assert half[:2] == [300.0, 300.0]
    assert center[2] + half[2] == pytest.approx(ANCHOR[2])


@pytest.mark.parametrize('k', [0, 7, N_FRAMES - 1])
def test_cable_points_equal_the_input(saved: tuple[Path, Recording], k: int) -> None:
    _, rec = saved
    strips = np.array(rec.at('world/tether/cable', k)['LineStrips3D:strips'])
    assert strips.shape == (N_POINTS - 1, 2, 3)
    np.testing.assert_array_equal(strips[1:, 0], strips[:-1, 1])  # a connected polyline
    polyline = np.vstack([strips[:, 0], strips[-1:, 1]])
    # float32 in the file: ~3e-5 m resolution at 560 m.
    np.testing.assert_allclose(polyline, FRAMES[k].cable_points, rtol=0, atol=1e-4)


def test_over_limit_segments_are_red_and_the_rest_follow_the_colour_map(
    saved: tuple[Path, Recording],
) -> None:
    _, rec = saved
    n_over = 0
    for k, f in enumerate(FRAMES):
        colors = np.array(rec.at('world/tether/cable', k)['LineStrips3D:colors'], dtype=np.uint32)
        seg_tension = np.maximum(f.cable_tension[:-1], f.cable_tension[1:])
        over = seg_tension > TENSILE_LIMIT_N
        n_over += int(over.sum())
        assert np.all(colors[over] == OVER)
        assert not np.any(colors[~over] == OVER)
        np.testing.assert_array_equal(colors, tension_colors(seg_tension))
    assert n_over > 0  # the frames do reach the limit (k >= 12)
    last = np.array(rec.at('world/tether/cable', N_FRAMES - 1)['LineStrips3D:colors'])
    assert last[-1] == OVER and last[0] != OVER  # top over the limit, anchor end below


@pytest.mark.parametrize('k', [0, 5, N_FRAMES - 1])
def test_balloon_transform_matches_pose(saved: tuple[Path, Recording], k: int) -> None:
    _, rec = saved
    tf = rec.at('world/balloon', k)
    w, x, y, z = FRAMES[k].balloon_quaternion
    # rerun stores (x, y, z, w); VizFrame is (w, x, y, z).
    np.testing.assert_allclose(tf['Transform3D:quaternion'], [[x, y, z, w]], rtol=0, atol=1e-7)
    np.testing.assert_allclose(
        tf['Transform3D:translation'], [FRAMES[k].balloon_position], rtol=0, atol=1e-4
    )


def test_bridle_and_force_arrows(saved: tuple[Path, Recording]) -> None:
    _, rec = saved
    k = 9
    f = FRAMES[k]
    np.testing.assert_allclose(
        rec.at('world/tether/bridle', k)['LineStrips3D:strips'], f.bridle_lines, atol=1e-4
    )
    anchor = rec.at('world/forces/anchor', k)
    np.testing.assert_allclose(anchor['Arrows3D:origins'], [f.cable_points[0]], atol=1e-4)
    # 5 m per kN (the default).
    np.testing.assert_allclose(
        anchor['Arrows3D:vectors'], [5 * f.anchor_force / 1000.0], rtol=1e-6
    )
    balloon = rec.at('world/forces/balloon', k)
    np.testing.assert_allclose(balloon['Arrows3D:origins'], [f.balloon_position], atol=1e-4)
    np.testing.assert_allclose(
        balloon['Arrows3D:vectors'], [5 * f.balloon_force / 1000.0], rtol=1e-6
    )


def test_wind_is_sent_when_it_changes_only(saved: tuple[Path, Recording]) -> None:
    _, rec = saved
    assert sorted(rec.temporal['world/wind']) == [stamp(0), stamp(10)]
    for k in (0, 10):
        arrows = rec.at('world/wind', k)
        wl = FRAMES[k].wind_levels
        origins = np.array(arrows['Arrows3D:origins'])
        np.testing.assert_allclose(origins[:, 2], wl[:, 0], atol=1e-4)  # at their heights
        np.testing.assert_allclose(
            origins[:, :2],
            np.broadcast_to([ANCHOR[0], ANCHOR[1] + WIND_MAST_OFFSET_M], (len(wl), 2)),
        )  # on the mast
        np.testing.assert_allclose(arrows['Arrows3D:vectors'], wl[:, 1:] * 5.0, rtol=1e-6)


@pytest.mark.parametrize(
    ('entity', 'attr'),
    [
        ('plots/tension/max', 'max_tension_n'),
        ('plots/tension/anchor', 'anchor_tension_n'),
        ('plots/attitude/pitch', 'pitch_deg'),
        ('plots/attitude/yaw', 'yaw_deg'),
        ('plots/attitude/roll', 'roll_deg'),
        ('plots/balloon/x_disp', 'x_disp_m'),
        ('plots/balloon/y_disp', 'y_disp_m'),
    ],
)
def test_series_match_the_inputs_at_their_sim_time(
    saved: tuple[Path, Recording], entity: str, attr: str
) -> None:
    _, rec = saved
    got = {ns: c['Scalars:scalars'] for ns, c in rec.temporal[entity].items()}
    assert got == {stamp(k): [getattr(f, attr)] for k, f in enumerate(FRAMES)}  # float64


def test_limit_line_and_optional_real_time_factor(saved: tuple[Path, Recording]) -> None:
    _, rec = saved
    limit = {ns: c['Scalars:scalars'] for ns, c in rec.temporal['plots/tension/limit'].items()}
    assert limit == {stamp(k): [13800.0] for k in range(N_FRAMES)}
    rtf = {
        ns: c['Scalars:scalars']
        for ns, c in rec.temporal['plots/performance/real_time_factor'].items()
    }
    # None (even frames) is not logged.
    assert rtf == {stamp(k): [f.real_time_factor] for k, f in enumerate(FRAMES) if k % 2}
    assert rec.static['plots/tension/limit']['SeriesLines:names'] == ['limit 13.8 kN']


def test_file_has_a_blueprint_and_passes_rrd_verify(saved: tuple[Path, Recording]) -> None:
    path, _ = saved
    reader = RrdReader(path)
    assert [r.application_id for r in reader.recordings()] == ['test_rerun_view']
    assert len(reader.blueprints()) == 1
    proc = subprocess.run(
        [_rerun_cli(), 'rrd', 'verify', str(path)], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr


# -- options, inputs, independence ----------------------------------------------------------
def test_tension_colour_map() -> None:
    c = tension_colors([-500.0, 0.0, 6900.0, 13800.0, 13800.1, 2e5])
    viridis_low, viridis_high = (
        (68 << 24) | (1 << 16) | (84 << 8) | 255,
        (253 << 24) | (231 << 16) | (37 << 8) | 255,
    )
    assert c[0] == c[1] == viridis_low  # compression takes the lowest colour
    assert c[3] == viridis_high  # at the limit: still the map's top (yellow), not red
    assert c[4] == c[5] == OVER
    assert len({int(v) for v in c[:4]}) == 3
    assert OVER == (OVER_LIMIT_COLOR[0] << 24) | OVER_LIMIT_COLOR[3]


@pytest.mark.parametrize(
    ('name', 'value', 'message'),
    [
        ('cable_points', np.zeros((5, 2)), r'cable_points: expected shape \(k, 3\)'),
        ('cable_tension', np.zeros(4), r'cable_tension: expected shape \(5,\)'),
        ('balloon_quaternion', np.zeros(3), r'balloon_quaternion: expected shape \(4,\)'),
        ('wind_levels', np.zeros((3, 3)), r'wind_levels: expected shape \(k, 4\)'),
        ('bridle_lines', np.zeros((3, 3)), r'bridle_lines: expected shape \(k, 2, 3\)'),
    ],
)
def test_frame_rejects_wrong_shapes(name: str, value: np.ndarray, message: str) -> None:
    kwargs: dict[str, Any] = {
        't': 0.0,
        'cable_points': np.zeros((5, 3)),
        'cable_tension': np.zeros(5),
        name: value,
    }
    with pytest.raises(ValueError, match=message):
        VizFrame(**kwargs)


def test_bare_cable_frame_logs_only_the_cable(tmp_path: Path) -> None:
    pts = np.c_[np.zeros(3), np.zeros(3), [0.0, 10.0, 20.0]]
    path = tmp_path / 'bare.rrd'
    record(path, [VizFrame(t=0.0, cable_points=pts, cable_tension=[1.0, 2.0, 3.0])])
    rec = read_rrd(path)
    assert {e for e in rec.temporal if e.startswith('world/')} == {'world/tether/cable'}
    assert set(rec.temporal) - {'world/tether/cable'} == {'plots/tension/limit'}


def test_views_are_independent_of_each_other_and_of_the_global_recording(tmp_path: Path) -> None:
    with (
        RerunView('view_a', 'save', path=tmp_path / 'a.rrd') as a,
        RerunView('view_b', 'save', path=tmp_path / 'b.rrd') as b,
    ):
        for k in range(4):
            a.log(FRAMES[k])
            b.log(FRAMES[k + 10])
    assert rr.get_global_data_recording() is None
    ra, rb = read_rrd(tmp_path / 'a.rrd'), read_rrd(tmp_path / 'b.rrd')
    assert sorted(ra.temporal['plots/tension/max']) == [stamp(k) for k in range(4)]
    assert sorted(rb.temporal['plots/tension/max']) == [stamp(k) for k in range(10, 14)]
    assert RrdReader(tmp_path / 'b.rrd').recordings()[0].application_id == 'view_b'


# -- live modes: servers on 127.0.0.1 only --------------------------------------------------
def _rerun_cli() -> str:
    """The venv's ``rerun`` command (rerun-sdk's Python wrapper around the binary)."""
    cli = Path(sys.executable).parent / 'rerun'
    assert cli.exists(), cli
    return str(cli)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return int(s.getsockname()[1])


def _listen_addresses(port: int) -> set[str]:
    """Local addresses of the TCP sockets in LISTEN state on ``port`` (from /proc/net)."""
    found = set()
    for table in ('/proc/net/tcp', '/proc/net/tcp6'):
        with open(table) as fh:
            next(fh)
            for line in fh:
                local, state = line.split()[1], line.split()[3]
                addr, port_hex = local.split(':')
                if state != '0A' or int(port_hex, 16) != port:
                    continue
                if len(addr) == 8:
                    found.add(socket.inet_ntoa(bytes.fromhex(addr)[::-1]))
                else:
                    found.add('::' if int(addr, 16) == 0 else f'ipv6:{addr}')
    return found


def _wait_for(predicate: Any, timeout_s: float = 10.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, 'timed out'
        time.sleep(0.05)


def _frames_in(path: Path) -> int:
    if not path.exists() or path.stat().st_size == 0:
        return 0
    try:
        return len(read_rrd(path, footer=False).temporal.get('world/tether/cable', {}))
    except Exception:  # a partly written file
        return 0


@dataclass
class Server:
    port: int
    out: Path
    proc: subprocess.Popen[bytes]

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


@pytest.fixture
def saving_server(tmp_path: Path) -> Iterator[Server]:
    """A rerun gRPC server (the CLI's --save mode: no window) on 127.0.0.1:port."""
    port, out = _free_port(), tmp_path / 'received.rrd'
    server = Server(
        port,
        out,
        subprocess.Popen(
            viewer_command(port, '5%', ['--save', str(out)]),
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
        ),
    )
    try:
        _wait_for(lambda: _listen_addresses(port))
        assert _listen_addresses(port) == {'127.0.0.1'}
        yield server
    finally:
        server.stop()


def test_spawned_viewer_listens_on_loopback_only_and_receives_the_frames(tmp_path: Path) -> None:
    port, out = _free_port(), tmp_path / 'spawned.rrd'
    view = RerunView(
        'test_spawn',
        'spawn',
        port=port,
        viewer_args=['--save', str(out)],
        viewer_memory_limit='5%',
    )
    try:
        assert view.viewer_process is not None
        assert _listen_addresses(port) == {'127.0.0.1'}
        assert view.url == f'rerun+http://127.0.0.1:{port}/proxy'
        view.log_static()
        for f in FRAMES[:5]:
            view.log(f)
        view.close()
        _wait_for(lambda: _frames_in(out) == 5)
    finally:
        view.close()
        code = view.stop_viewer()
    assert code is not None and view.viewer_process is None
    rec = read_rrd(out, footer=False)
    np.testing.assert_allclose(
        np.array(rec.at('world/tether/cable', 4)['LineStrips3D:strips'])[:, 0],
        FRAMES[4].cable_points[:-1],
        atol=1e-4,
    )


def test_spawn_reuses_a_viewer_already_on_the_port(saving_server: Server) -> None:
    port, out = saving_server.port, saving_server.out
    with pytest.warns(RuntimeWarning, match='already listens'):
        view = RerunView('test_reuse', 'spawn', port=port)
    with view:
        assert view.viewer_process is None
        view.log(FRAMES[0])
    _wait_for(lambda: _frames_in(out) == 1)


def test_connect_streams_to_a_running_server(saving_server: Server) -> None:
    port, out = saving_server.port, saving_server.out
    with RerunView('test_connect', 'connect', url=f'rerun+http://127.0.0.1:{port}/proxy') as view:
        for f in FRAMES[:3]:
            view.log(f)
    _wait_for(lambda: _frames_in(out) == 3)


def test_a_viewer_that_goes_away_blocks_nothing_and_close_does_not_raise(
    saving_server: Server,
) -> None:
    view = RerunView(
        'test_gone', 'connect', url=f'rerun+http://127.0.0.1:{saving_server.port}/proxy'
    )
    view.log(FRAMES[0])
    view.flush()
    saving_server.stop()  # the user closes the viewer mid-run
    t0 = time.monotonic()
    for f in FRAMES[1:]:
        view.log(f)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', RuntimeWarning)  # 'could not deliver everything'
        view.close()
    assert time.monotonic() - t0 < 5.0


def test_unknown_mode_is_refused() -> None:
    with pytest.raises(ValueError, match="mode must be 'spawn', 'connect', 'save' or 'serve'"):
        RerunView('test_mode', 'show')  # type: ignore[arg-type]


def test_served_grpc_server_listens_on_loopback_only(tmp_path: Path) -> None:
    port = _free_port()
    view = RerunView('test_serve', 'serve', port=port)
    try:
        assert view.url == f'rerun+http://127.0.0.1:{port}/proxy'
        assert _listen_addresses(port) == {'127.0.0.1'}
        view.log(FRAMES[0])
    finally:
        view.close()
    _wait_for(lambda: not _listen_addresses(port))


def test_winch_plots_follow_the_frames_and_have_their_own_view(tmp_path: Path) -> None:
    """With ``winch=True`` the layout gains a winch plot and the frames' paid-out length
    and line speed are logged at their sim_time; frames without a winch log none."""
    import dataclasses

    frames = [
        dataclasses.replace(f, winch_length_m=600.0 + 0.5 * k, winch_speed_m_s=0.5)
        for k, f in enumerate(FRAMES)
    ]
    path = tmp_path / 'winch.rrd'
    record(path, frames, winch=True, series_flush_s=0.0)
    rec = read_rrd(path)
    got = {ns: c['Scalars:scalars'] for ns, c in rec.temporal['plots/winch/paid_out'].items()}
    assert got == {stamp(k): [600.0 + 0.5 * k] for k in range(N_FRAMES)}
    assert rec.static['plots/winch/line_speed']['SeriesLines:names'] == ['line speed [m/s]']
    for winch, expected in ((True, 5), (False, 4)):
        view = RerunView('t', 'save', path=tmp_path / f'b{winch}.rrd', winch=winch)
        try:
            plots = view.blueprint().root_container.contents[1].contents
            origins = [str(v.origin) for v in plots]
        finally:
            view.close()
        assert len(origins) == expected and ('plots/winch' in origins) == winch
    plain = read_rrd(_saved_plain(tmp_path))
    assert 'plots/winch/paid_out' not in plain.temporal


def _saved_plain(tmp_path: Path) -> Path:
    path = tmp_path / 'plain.rrd'
    record(path, series_flush_s=0.0)
    return path
