"""The plant node's two classes: main picks the one of the ``mode`` parameter."""

import pytest

from twolink_ros.ros.plant_node import LockstepPlant, plant_class, RealtimePlant


@pytest.mark.parametrize('argv, expected', [
    (['plant'], LockstepPlant),
    (['plant', '--ros-args', '-p', 'mode:=realtime'], RealtimePlant),
    (['plant', '--ros-args', '-p', 'plant:mode:=realtime'], RealtimePlant),
    (['plant', '--ros-args', '-p', 'mode:=lockstep'], LockstepPlant),
    (['plant', '--ros-args', '-p', 'controller:mode:=realtime'], LockstepPlant),
    # A bad argument: run() refuses it on one line (exit 2) whichever class it gets.
    (['plant', '--ros-args', '-p', 'mode:=sometimes'], LockstepPlant),
])
def test_mode_picks_the_class(argv, expected):
    assert plant_class(argv) is expected


def test_mode_from_a_params_file(tmp_path):
    params = tmp_path / 'p.yaml'
    params.write_text('plant:\n  ros__parameters:\n    mode: realtime\n')
    assert plant_class(['plant', '--ros-args', '--params-file', str(params)]) is RealtimePlant


def test_each_class_is_one_mode():
    assert (LockstepPlant.mode, RealtimePlant.mode) == ('lockstep', 'realtime')
    assert not hasattr(RealtimePlant, '_maybe_advance')
    assert not hasattr(LockstepPlant, '_realtime_tick')
