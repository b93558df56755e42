"""tether-winch's command line, without ROS: what it accepts and refuses."""

from __future__ import annotations

import pytest

from tether_msgs_bridge.winch_cli import _parser


def test_speed_stop_brake_and_state_parse():
    p = _parser()
    assert p.parse_args(['speed', '1.5']).speed == 1.5
    assert p.parse_args(['speed', '-0.5']).speed == -0.5
    assert p.parse_args(['stop']).action == 'stop'
    assert p.parse_args(['brake', 'on']).state == 'on'
    a = p.parse_args(['--namespace', 'b1', '--timeout', '3', 'state'])
    assert (a.namespace, a.timeout, a.action) == ('b1', 3.0, 'state')


@pytest.mark.parametrize('argv', [['speed', 'nan'], ['speed', 'inf'], ['speed', 'fast'],
                                  ['brake', 'maybe'], ['speed'], []])  # fmt: skip
def test_bad_arguments_are_refused(argv, capsys):
    with pytest.raises(SystemExit) as e:
        _parser().parse_args(argv)
    assert e.value.code == 2


def test_no_simulator_is_said_with_what_to_start(tmp_path):
    # a user who forgot the winch (or the namespace) gets exit 2 and what to run
    import os
    import subprocess
    import sys
    from pathlib import Path

    exe = Path(sys.executable).parent / 'tether-winch'
    p = subprocess.run(
        [str(exe), '--timeout', '0.5', '--namespace', f'nobody_{os.getpid()}', 'speed', '1'],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert p.returncode == 2, p.stderr
    assert 'no simulator on' in p.stderr and '--set winch.' in p.stderr
