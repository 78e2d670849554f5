"""
The margins of each law (analysis/margins.py): searched outwards, each point its own run.

A short paper-arm scenario (0.8 s, the window from 0.4 s): every point the search says
is ok or not is checked against ``simulate`` of that scenario, and the comparison page
shows the table.
"""

from dataclasses import replace
import json

import numpy as np
import pytest
from support import ROOT
from twolink_ros.analysis import margins
from twolink_ros.analysis.compare import write_comparison_results
from twolink_ros.cli.main import main
from twolink_ros.core.batch import Lanes
from twolink_ros.core.metrics import tracking_threshold
from twolink_ros.core.references import QuinticReference, WaypointReference
from twolink_ros.core.simulation import simulate
from twolink_ros.formats.params_file import load_scenario

PAPER = ROOT / 'config' / 'paper.yaml'
SETTLE = 0.4
LAWS = ('absmc', 'pd_gravity')


@pytest.fixture(scope='module')
def short():
    return replace(load_scenario(PAPER), duration=0.8)


@pytest.fixture(scope='module')
def found(short):
    return margins.margins(short, LAWS, tracking_threshold(short.reference), SETTLE)


def _tracks(scenario, law, threshold) -> bool:
    run = simulate(scenario, controller=law)
    late = run.t >= SETTLE - 1e-12
    return bool(np.isfinite(run.q).all() and np.abs(run.e1[late]).max() <= threshold)


def _variation(run):
    return np.abs(np.diff(run.tau, axis=0)).sum(axis=0) / run.t[-1]


def test_the_threshold_is_a_tenth_of_the_references_half_range():
    # the paper's 0.5 rad sine, the Panda's 0.2 rad
    assert tracking_threshold(load_scenario(PAPER).reference) == 0.05
    assert tracking_threshold(load_scenario(ROOT / 'config' / 'panda.yaml').reference) == 0.02
    assert QuinticReference(start=(0.0, 1.0), goal=(0.4, 0.0)).half_range == 0.5
    waypoints = WaypointReference([0, 1, 2], [[0, 0], [0.3, -0.1], [0.1, 0.2]])
    assert waypoints.half_range == pytest.approx(0.15)
    with pytest.raises(ValueError, match='does not move'):
        tracking_threshold(replace(load_scenario(PAPER).reference, amplitude=(0.0, 0.0)))


def test_a_margin_is_the_last_ok_value_before_the_first_failure():
    m = margins.Margin('latency', 0.0, True, up=[(1.0, True), (2.0, False)], grid_up=3)
    assert m.margin == 1.0 and not m.floor and margins.describe(m) == '1'
    m = margins.Margin('noise', 0.0, True, up=[(1e-5, True), (1e-4, True)], grid_up=2)
    assert m.margin == 1e-4 and m.floor and margins.describe(m, 'rad') == '>= 0.0001 rad'
    m = margins.Margin('k2 j', 1.0, False, grid_up=2, grid_down=2)
    assert m.margin is None and m.lowest is None and m.next_values([10.0], [0.1]) == []
    assert margins.describe_k2(m) == 'fails as configured'
    m = margins.Margin('k2 j', 1.0, True, up=[(10.0, False)], down=[(0.1, True)],
                       grid_up=2, grid_down=1)
    assert margins.describe_k2(m) == '<= x0.1 .. x1'
    assert m.next_values([10.0, 100.0], [0.1]) == []  # up failed, down at its end


def test_each_point_of_the_search_is_its_own_run(short, found):
    """Every value tried tracks, or not, as ``simulate`` of that one scenario says."""
    threshold = tracking_threshold(short.reference)
    assert set(found.found) == set(LAWS)
    assert set(found.found['pd_gravity']) == {'latency', 'noise'}  # no payload on RK4
    assert set(found.found['absmc']) == {'latency', 'noise', 'k2 joint1', 'k2 joint2'}
    checked = 0
    for law, per_law in found.found.items():
        for name in ('latency', 'noise'):
            m = per_law[name]
            assert m.configured_ok == _tracks(short, law, threshold)
            assert m.up, (law, name)  # the search went outwards
            for value, ok in m.up[-2:]:  # the last ok one and the first failure
                lane = Lanes.like(short, 1, **{margins.AXES[name][2]: [value]})
                tracks = _tracks(lane.scenario(short, 0), law, threshold)
                assert tracks == ok, (law, name, value)
                checked += 1
            assert m.margin == max([m.configured] + [v for v, ok in m.up if ok])
    # k2: tracking, and no joint's torque chattering more than K2_CHATTER x configured
    calm = _variation(simulate(short, controller='absmc'))
    for joint, j in (('joint1', 0), ('joint2', 1)):
        m = found.found['absmc'][f'k2 {joint}']
        assert [v for v, _ in m.up] == [f for f in margins.K2_FACTORS if f > 1][:len(m.up)]
        for side in (m.up, m.down):
            for factor, ok in side[-2:]:
                k2 = np.array([short.controller.law_gains['absmc'].k2])
                k2[0, j] *= factor
                lane = Lanes.like(short, 1, gains={'absmc.k2': k2}).scenario(short, 0)
                run = simulate(lane, controller='absmc')
                expected = (_tracks(lane, 'absmc', threshold)
                            and bool(np.all(_variation(run) <= margins.K2_CHATTER * calm)))
                assert expected == ok, (joint, factor)
                checked += 1
    assert checked >= 8


def test_the_comparison_page_shows_them(short, found, tmp_path):
    results = {law: simulate(short, controller=law) for law in LAWS}
    write_comparison_results(results, tmp_path / 'cmp', settle=SETTLE, margins=found)
    page = (tmp_path / 'cmp' / 'comparison.md').read_text()
    assert margins.TITLE in page and '| pd_gravity |' in page
    assert f'within {found.threshold:.3g} rad' in page
    saved = json.loads((tmp_path / 'cmp' / 'comparison.json').read_text())['margins']
    assert saved['laws']['absmc']['latency']['margin'] == found.found['absmc'][
        'latency'].margin
    assert saved['threshold'] == found.threshold


def test_margins_only_with_compare(capsys):
    assert main(['run', str(PAPER), '--no-margins']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ['twolink run: error: --no-margins: only with --compare (the margins are '
                   'part of the comparison)'], err
