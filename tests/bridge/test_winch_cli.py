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
