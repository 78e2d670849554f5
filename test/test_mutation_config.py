"""
core/config.py: the Scenario's defaults, checks and step count, and the graph's overrides.

What a mutation run found no test pinned (docs/MUTATION.md lists the mutants each test
kills).
"""

import dataclasses
from dataclasses import replace

import pytest
from support import ROOT
from twolink_ros.core.config import (graph_overrides, ignored_bag_settings, require_finite_run,
                                     Scenario, scenario_from_params)
from twolink_ros.core.disturbances import Impulse, Pulse
from twolink_ros.core.errors import ConfigError
from twolink_ros.core.params import PLANT
from twolink_ros.formats.params_file import load_scenario

PAPER = load_scenario(ROOT / 'config' / 'paper.yaml')  # 1 kHz, a torque pulse of 0.1 s
PERIOD = 1.0 / PAPER.plant.rate


def _with_widths(torque: float = None, tip: float = None) -> Scenario:
    """Return the paper scenario with a torque pulse and a tip impulse of these widths [s]."""
    d = PAPER.disturbance
    if torque is not None:
        d = replace(d, torque=replace(d.torque, pulse=replace(d.torque.pulse, width=torque)))
    if tip is not None:
        d = replace(d, tip=replace(d.tip, impulse=Impulse(1.0, tip, (0.0, 0.5))))
    return replace(PAPER, disturbance=d)


def test_scenario_defaults_are_the_schema_defaults():
    defaults = {spec.name: spec.default for spec in PLANT}
    scenario = Scenario(PAPER.joints, PAPER.plant, PAPER.reference, PAPER.disturbance,
                        PAPER.controller)
    assert (scenario.duration, scenario.mode) == (defaults['duration'], defaults['mode'])


def test_scenario_is_frozen():
    """Its checks run when it is built: a field set afterwards would skip them."""
    with pytest.raises(dataclasses.FrozenInstanceError):
        PAPER.duration = -1.0


def test_a_duration_is_kept_as_a_float():
    duration = replace(PAPER, duration=2).duration
    assert duration == 2.0 and type(duration) is float


def test_a_negative_duration_is_refused_naming_plant_duration():
    with pytest.raises(ConfigError) as err:
        replace(PAPER, duration=-1.0)
    assert str(err.value) == 'plant.duration: must be >= 0, got -1.0'


@pytest.mark.parametrize('where', ['torque', 'tip'])
def test_a_pulse_or_impulse_of_one_period_is_seen_a_shorter_one_is_refused(where):
    assert _with_widths(**{where: PERIOD}).disturbance is not None
    with pytest.raises(ConfigError) as err:
        _with_widths(**{where: 0.0009})
    assert str(err.value) == (f'disturbance.{where}: a pulse or impulse width 0.0009 s is '
                              'shorter than the control period 0.001 s and would not be seen')


def test_an_inactive_pulse_of_any_width_is_not_checked():
    d = PAPER.disturbance
    quiet = replace(d.torque, pulse=Pulse(0.0, 1e-6, (0.0, 0.0)))
    assert replace(PAPER, disturbance=replace(d, torque=quiet)).steps == PAPER.steps


def test_steps_are_the_control_periods_of_the_run_rounded():
    assert PAPER.steps == 20_000
    assert replace(PAPER, duration=0.0024).steps == 2
    assert replace(PAPER, duration=0.0026).steps == 3


def test_a_run_of_the_graph_waits_for_the_controller_and_the_recorder():
    """Two subscribers by default; one without the recorder; the file's if keep and more."""
    assert graph_overrides({}) == {'plant': {'wait_for_subscribers': 2}}
    assert graph_overrides({}, record=False) == {'plant': {'wait_for_subscribers': 1}}
    five = {'plant': {'wait_for_subscribers': 5}}
    assert graph_overrides(five)['plant'] == {'wait_for_subscribers': 2}
    assert graph_overrides(five, keep_subscribers=True)['plant'] == {'wait_for_subscribers': 5}
    assert graph_overrides({'plant': {'wait_for_subscribers': 1}}, keep_subscribers=True)[
        'plant'] == {'wait_for_subscribers': 2}
    assert graph_overrides({}, duration=3.0, controller='smc') == {
        'plant': {'duration': 3.0, 'wait_for_subscribers': 2}, 'controller': {'type': 'smc'}}


def test_a_misspelt_node_section_is_one_line_another_nodes_is_left_to_it():
    with pytest.raises(ConfigError) as err:
        scenario_from_params({'contoller': {}})
    assert str(err.value) == 'contoller: unknown node section (did you mean controller?)'
    assert scenario_from_params({'robot_state_publisher': {'x': 1}}).joints == (
        'joint1', 'joint2')


def test_nodes_of_other_joints_are_one_line_naming_each_nodes():
    with pytest.raises(ConfigError) as err:
        scenario_from_params({'plant': {'joints': ['a', 'b']},
                              'controller': {'joints': ['c', 'd']}})
    assert str(err.value) == (
        "joints: every node must use the same joints, got {'plant': ('a', 'b'), "
        "'trajectory': ('c', 'd'), 'disturbance': ('c', 'd'), 'controller': ('c', 'd')}")


IGNORED = ("ignored: this run records into runs/b (a params file neither names a run's bag "
           'nor lets it replace one)')


@pytest.mark.parametrize('recorder, line', [
    ({'bag': 'old', 'overwrite': True},
     f"p.yaml: recorder.bag: 'old' and recorder.overwrite: True {IGNORED}"),
    ({'overwrite': True}, f'p.yaml: recorder.overwrite: True {IGNORED}'),
    ({'bag': 'old', 'overwrite': False}, f"p.yaml: recorder.bag: 'old' {IGNORED}"),
    ({'bag': '', 'overwrite': False}, None),
    ({'bag': None}, None),
])
def test_a_params_files_bag_and_overwrite_are_named_as_ignored(recorder, line):
    assert ignored_bag_settings({'recorder': recorder}, 'runs/b', 'p.yaml') == line
    assert ignored_bag_settings({}, 'runs/b', 'p.yaml') is None


def test_an_offline_run_needs_a_duration():
    assert require_finite_run(replace(PAPER, duration=1e-3)).duration == 1e-3
    with pytest.raises(ConfigError) as err:
        require_finite_run(replace(PAPER, duration=0.0))
    assert str(err.value) == ('plant.duration: an offline run needs a duration > 0 s, got 0 '
                              '(0 = until stopped, for the graph only)')
