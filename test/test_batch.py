"""The batched closed loop against ``simulate``, lane by lane, and its lane bookkeeping."""

import csv
from dataclasses import fields, replace
import json
from pathlib import Path

import numpy as np
from numpy.testing import assert_allclose, assert_array_equal
import pytest

from twolink_ros.cli.main import main
from twolink_ros.core import batch
from twolink_ros.core.batch import LANE_FIELDS, Lanes, simulate_batch
from twolink_ros.core.controllers import LAWS
from twolink_ros.core.disturbances import (DisturbanceConfig, Impulse, Noise, Pulse, Sine,
                                           Step)
from twolink_ros.core.errors import ConfigError
from twolink_ros.core.metrics import compute_metrics, convergence_time
from twolink_ros.core.model import Friction, UrdfArm
from twolink_ros.core.real_arm import Actuator, Sensor
from twolink_ros.core.references import SineReference
from twolink_ros.core.simulation import simulate
from twolink_ros.formats.params_file import load_scenario
from twolink_ros.runtime.cluster import run_batch

PAPER = Path(__file__).resolve().parents[1] / 'config' / 'paper.yaml'


@pytest.fixture(scope='module')
def paper():
    return load_scenario(PAPER)


@pytest.fixture(scope='module')
def short(paper):
    """Shorten the paper scenario to 0.9 s, pulse at 0.4 s, RK4 with 4 substeps."""
    torque = paper.disturbance.torque
    torque = replace(torque, pulse=replace(torque.pulse, start=0.4))
    return replace(paper, duration=0.9, plant=replace(paper.plant, substeps=4),
                   disturbance=replace(paper.disturbance, torque=torque))


@pytest.fixture(scope='module')
def lanes():
    # Lane 3 asks for more torque than the URDF effort limit at the start (saturation).
    return Lanes(mass_scale=[1.0, 0.7, 1.5, 2.5],
                 pulse_amplitude=[[0.5, 0.5], [1.0, -0.3], [0.0, 0.2], [0.5, 0.5]],
                 viscous_scale=[1.0, 2.0, 0.0, 1.0], coulomb_scale=[1.0, 0.5, 3.0, 1.0],
                 gains={'absmc.k2': [10.0, 5.0, 20.0, 10.0]})


# The settle time as the loop stamps step 300 (k * period_ns * 1e-9), so that the window's
# first step is exactly at it (0.3 itself is not a sample time in floats).
SETTLE = 300 * 1_000_000 * 1e-9


@pytest.fixture(scope='module')
def absmc_runs(short, lanes):
    batch = simulate_batch(short, lanes, record=True, settle=SETTLE)
    singles = [simulate(lanes.scenario(short, i)) for i in range(len(lanes))]
    return batch, singles


def test_each_absmc_lane_equals_simulate(absmc_runs):
    batch, singles = absmc_runs
    for i, single in enumerate(singles):
        for name in ('q', 'v', 'tau', 'phi_hat', 'e1'):
            assert_allclose(batch.series[name][:, i], getattr(single, name), rtol=0.0,
                            atol=1e-9, err_msg=f'lane {i} {name}')
    assert_allclose(batch.series['t'], singles[0].t, rtol=0.0, atol=0.0)


def test_lane_scenario_carries_the_variation(short, lanes):
    sc = lanes.scenario(short, 1)
    assert sc.controller.model.m1 == pytest.approx(0.7 * short.controller.model.m1)
    assert sc.controller.model.I2 == pytest.approx(0.7 * short.controller.model.I2)
    assert sc.controller.law_gains['absmc'].k2 == (5.0, 5.0)
    assert sc.disturbance.torque.pulse.amplitude == (1.0, -0.3)
    assert sc.plant.friction.viscous == pytest.approx(
        tuple(2.0 * np.asarray(short.plant.friction.viscous)))
    assert sc.plant.arm == short.plant.arm


def test_running_metrics_equal_metrics_of_the_series(absmc_runs, short):
    batch, singles = absmc_runs
    tol = batch.tolerance
    for i, r in enumerate(singles):
        after = r.t >= batch.settle
        assert after.sum() == len(r.t) - 300  # the window starts at step 300
        assert_allclose(batch.max_abs_error[i], np.abs(r.e1).max(axis=0), atol=1e-9)
        assert_allclose(batch.max_error_after_settle[i], np.abs(r.e1[after]).max(axis=0),
                        atol=1e-9)
        assert_allclose(batch.rms_error_after_settle[i],
                        np.sqrt(np.mean(r.e1[after] ** 2, axis=0)), atol=1e-9)
        assert_allclose(batch.peak_torque[i], np.abs(r.tau).max(axis=0), atol=1e-9)
        # A saturated step holds the torque at its limit (clipped), per joint.
        limit = np.asarray(short.controller.torque_limit)
        assert_array_equal(batch.saturated_fraction[i],
                           np.mean(np.abs(r.tau) == limit, axis=0))
        metrics = compute_metrics(r.t, r.e1, r.tau, r.phi, r.phi_hat)
        assert_allclose(batch.torque_variation[i],
                        [j.torque_variation for j in metrics.joints], rtol=1e-9)
        assert_allclose(batch.phi_hat_final[i], r.phi_hat[-1], atol=1e-9)
        expected = [convergence_time(r.t, r.e1[:, j], tol) for j in range(2)]
        assert_array_equal(batch.convergence_time[i], expected)
    assert batch.finite.all()
    assert batch.saturated_fraction.max() > 0.0  # lane 3 saturates: the count is seen


@pytest.mark.parametrize('kind', ['computed_torque', 'smc', 'pd_gravity'])
def test_baseline_lanes_equal_simulate(short, lanes, kind):
    sc = replace(short, duration=0.5, plant=replace(short.plant, substeps=2))
    batch = simulate_batch(sc, lanes, controller=kind, record=True)
    assert batch.controller == kind
    for i in range(len(lanes)):
        single = simulate(lanes.scenario(sc, i), kind)
        for name in ('q', 'tau'):
            assert_allclose(batch.series[name][:, i], getattr(single, name), rtol=0.0,
                            atol=1e-9, err_msg=f'{kind} lane {i} {name}')


def test_one_substep_stays_close_to_simulate(short, lanes, absmc_runs):
    # What the sweep's default of one RK4 substep costs here (bench: 20 s, vs 10 substeps).
    fine = absmc_runs[0]
    coarse = simulate_batch(short, lanes, substeps=1, record=True)
    assert np.max(np.abs(coarse.series['q'] - fine.series['q'])) < 1e-5


def test_workers_give_the_same_metrics(short, lanes):
    sc = replace(short, duration=0.5)
    one = simulate_batch(sc, lanes, substeps=1, settle=0.2)
    two = run_batch(sc, lanes, substeps=1, settle=0.2, workers=2)
    for name in ('max_abs_error', 'max_error_after_settle', 'peak_torque',
                 'convergence_time', 'phi_hat_final', 'finite'):
        assert_allclose(getattr(two, name), getattr(one, name), rtol=0.0, atol=1e-12)


def test_shared_inputs_made_per_window_change_nothing(short, lanes, monkeypatch):
    """
    Per-step inputs made in windows (bounded memory) give the same numbers.

    A window of 7 steps puts the pulse onset and the settle time inside windows.
    """
    one = simulate_batch(short, lanes, record=True, settle=0.3)
    monkeypatch.setattr(batch, 'SHARED_WINDOW', 7)
    windowed = simulate_batch(short, lanes, record=True, settle=0.3)
    for name in ('max_abs_error', 'max_error_after_settle', 'rms_error_after_settle',
                 'convergence_time', 'peak_torque', 'torque_variation', 'phi_hat_final'):
        assert_array_equal(getattr(windowed, name), getattr(one, name), err_msg=name)
    for name, series in one.series.items():
        assert_array_equal(windowed.series[name], series, err_msg=name)


def test_diverging_lane_is_flagged_and_leaves_the_others_alone(paper):
    sc = replace(paper, duration=1.0)
    if hasattr(sc.controller, 'torque_limit'):  # unbounded torque, so that a lane can diverge
        sc = replace(sc, controller=replace(sc.controller, torque_limit=(1e12, 1e12)))
    lanes = Lanes.like(paper, 2, mass_scale=[1.0, 100.0])
    both = simulate_batch(sc, lanes, substeps=2, settle=0.5)
    alone = simulate_batch(sc, lanes.take(slice(0, 1)), substeps=2, settle=0.5)
    assert_array_equal(both.finite, [True, False])
    assert_array_equal(both.tracking_ok(0.05), [True, False])
    assert_allclose(both.max_abs_error[0], alone.max_abs_error[0], rtol=0.0, atol=1e-15)
    assert np.all(np.isinf(both.convergence_time[1]))


def test_grid_order_and_shape(paper):
    lanes, names, shape = Lanes.grid(paper, mass_scale=[0.5, 1.0, 2.0],
                                     pulse_amplitude=[0.0, 1.0])
    assert names == ('mass_scale', 'pulse_amplitude')
    assert shape == (3, 2) and len(lanes) == 6
    i = np.ravel_multi_index((2, 1), shape)
    assert lanes.mass_scale[i] == 2.0
    assert_array_equal(lanes.pulse_amplitude[i], [1.0, 1.0])
    assert lanes.gains == {}  # every lane the scenario's gains
    assert_array_equal(lanes.viscous_scale, 1.0)
    lanes, names, shape = Lanes.grid(paper, mass_scale=[0.5, 1.0], **{'smc.k': [4.0, 8.0, 9.0]})
    assert names == ('mass_scale', 'smc.k') and shape == (2, 3)
    assert_array_equal(lanes.gains['smc.k'][4], [8.0, 8.0])  # (1, 1): every joint's


def test_a_lane_like_the_scenario_is_the_scenario(paper):
    """Lanes.like: one lane by default, every scale 1, the scenario's pulse and gains."""
    lanes = Lanes.like(paper)
    assert len(lanes) == 1
    for name in ('mass_scale', 'viscous_scale', 'coulomb_scale'):
        assert_array_equal(getattr(lanes, name), [1.0])
    assert_array_equal(lanes.pulse_amplitude, [paper.disturbance.torque.pulse.amplitude])
    assert lanes.gains == {}
    assert lanes.scenario(paper, 0).controller == paper.controller


def test_lanes_hold_float_arrays_and_take_any_positive_value(paper):
    """Fields given as lists become float arrays; 0.5 is a valid scale and gain."""
    fields = {name: [0.5, 2] for name in ('mass_scale', 'viscous_scale', 'coulomb_scale')}
    lanes = Lanes(pulse_amplitude=[[0.0, 1], [2, 3.5]], **fields,
                  gains={'absmc.k2': [0.5, 2], 'absmc.phi_hat_limit': [1, 2]})
    for name in LANE_FIELDS:
        for value in getattr(lanes, name).values() if name == 'gains' else [getattr(lanes, name)]:
            assert type(value) is np.ndarray and value.dtype == float, name
    # one per lane: every joint's (a gain of one value per joint), or the lane's one
    assert_array_equal(lanes.gains['absmc.k2'], [[0.5, 0.5], [2.0, 2.0]])
    assert_array_equal(lanes.gains['absmc.phi_hat_limit'], [1.0, 2.0])
    with pytest.raises(ConfigError, match=r'^absmc\.k2\[0\]: must be > 0, got 0.0$'):
        Lanes.like(paper, 1, gains={'absmc.k2': 0.0})
    assert_array_equal(Lanes.like(paper, 1, viscous_scale=0.0).viscous_scale, [0.0])


def test_grid_axes_are_non_empty_lists(paper):
    """A single value is an axis of one; an empty or nested axis is refused by name."""
    lanes, _, shape = Lanes.grid(paper, **{'absmc.k2': [4.0]})
    assert shape == (1,) and len(lanes) == 1
    for bad in ([], [[1.0, 2.0], [3.0, 4.0]]):
        with pytest.raises(ConfigError, match=r'^absmc\.k2: expected a non-empty list of '
                                              r'values$'):
            Lanes.grid(paper, **{'absmc.k2': bad})
    with pytest.raises(ConfigError, match="^lanes: unknown field 'stiffness'$"):
        Lanes.like(paper, 1, stiffness=2.0)


def test_like_broadcasts_per_joint_pulse(paper):
    lanes = Lanes.like(paper, 2, pulse_amplitude=(0.3, 0.1))
    assert_array_equal(lanes.pulse_amplitude, [[0.3, 0.1], [0.3, 0.1]])


def test_sweep_command_writes_table_csv_json_plot(tmp_path, capsys):
    rc = main(['sweep', str(PAPER), '--mass-scale', '0.9', '1.1', '2', '--pulse', '0', '1', '2',
               '--duration', '0.8', '--settle', '0.4', '--out', str(tmp_path), '--quiet',
               '--workers', '1'])
    assert rc == 0
    table = capsys.readouterr().out
    assert 'tracking ok at' in table and 'max_e1' in table
    report = json.loads((tmp_path / 'sweep.json').read_text())
    assert report['shape'] == [2, 2] and len(report['points']) == 4
    assert report['points'][0]['mass_scale'] == 0.9 and report['points'][1]['pulse'] == 1.0
    with open(tmp_path / 'sweep.csv') as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 4 and {'max_err_1', 'rms_err_2', 'peak_tau_1', 'ok'} <= set(rows[0])
    assert (tmp_path / 'sweep.png').stat().st_size > 0


def test_sweep_flags_each_point_that_diverged_and_exits_1(tmp_path, capsys):
    """A 300 N m pulse throws the arm a turn off: that point says 'div', the sweep exit 1."""
    rc = main(['sweep', str(PAPER), '--pulse', '0', '300', '2', '--duration', '6.3',
               '--settle', '3', '--out', str(tmp_path), '--quiet', '--workers', '1'])
    out, err = capsys.readouterr()
    assert rc == 1
    rows = [line.split() for line in out.splitlines() if line.split()[:1] in (['0'], ['300'])]
    assert [r[-1] for r in rows] == ['yes', 'div'], out
    assert err.strip().splitlines()[-1].startswith(
        'twolink sweep: error: 1 of 2 points diverged (first: pulse 300: joint'), err
    report = json.loads((tmp_path / 'sweep.json').read_text())  # written in full
    assert [bool(p['diverged']) for p in report['points']] == [False, True]


def test_sweep_map_of_seven_joints_worst_and_per_joint_over_chosen_axes(tmp_path, capsys):
    """
    The Panda: the table's worst joint by default, each joint with --per-joint.

    A map per joint beside the worst-joint one, over the two axes --map-axes names
    (k2 and friction here, mass scale reduced by its worst case).
    """
    from twolink_ros.cli import sweep
    panda = str(PAPER.parent / 'panda.yaml')
    rc = main(['sweep', panda, '--mass-scale', '0.8', '1.2', '2', '--k2', '10', '30', '2',
               '--friction-scale', '0.5', '1.5', '2', '--duration', '0.3', '--settle', '0.1',
               '--out', str(tmp_path), '--quiet', '--workers', '1', '--per-joint',
               '--map-axes', 'k2', 'friction_scale'])
    assert rc == 0
    table = capsys.readouterr().out
    assert 'joint 1, 2, 3, 4, 5, 6, 7' in table and 'max_e7' in table
    report = json.loads((tmp_path / 'sweep.json').read_text())
    assert report['joints'] == 7 and report['map_axes'] == ['k2', 'friction_scale']
    for joint in range(1, 8):
        assert (tmp_path / f'sweep_joint{joint}.png').stat().st_size > 0
    worst = sweep._worst(report)
    each = np.array([sweep._worst(report, j) for j in range(1, 8)])
    assert_array_equal(worst, each.max(axis=0))
    assert worst.shape == (2, 2, 2) and not np.array_equal(each[0], each[6])
    main(['sweep', panda, '--mass-scale', '0.8', '1.2', '2', '--duration', '0.3', '--settle',
          '0.1', '--quiet', '--workers', '1'])
    assert 'worst of 7 joints' in capsys.readouterr().out


def test_sweep_map_axes_must_be_two_swept_axes(capsys):
    for axes in (['k2', 'pulse'], ['pulse', 'pulse']):
        assert main(['sweep', str(PAPER), '--quiet', '--map-axes', *axes]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith('twolink sweep: error: --map-axes:'), err


@pytest.mark.parametrize('extra, field', [
    (['--mass-scale', '0', '1', '3'], 'mass_scale'), (['--pulse', '0', '1', 'x'], '--pulse'),
    (['--k2', '1', '2', '0'], '--k2'), (['--duration', '2'], '--duration'),
    (['--latency', '0', '1', '3'], '--latency'), (['--payload', '0', '1', '2'], '--payload'),
    (['--noise', '-1', '0', '2'], 'position_noise'), (['--k2-joint', '1'], '--k2-joint'),
    (['--k2', '1', '2', '2', '--k2-joint', 'elbow'], '--k2-joint'),
    (['--gain', 'smc.kk', '1', '2', '2'], "--gain smc.kk: smc has no gain 'kk'"),
    (['--gain', 'smc.k', '1', '2', '2'], '--gain smc.k: smc.k is a gain of smc; the sweep '
                                         'runs absmc'),
    (['--controller', 'smc', '--gain', 'smc.k', '-1', '2', '2'], r'smc.k[0]: must be > 0'),
    (['--gain', 'absmc.phi_hat_limit', '0', '1', '2'], 'absmc.phi_hat_limit: must be > 0'),
    (['--gain', 'absmc.phi_hat_limit@1', '1', '2', '2'], '--gain absmc.phi_hat_limit@1'),
    (['--gain', 'absmc.h@3', '1', '2', '2'], '--gain absmc.h@3'),
    (['--k2', '1', '2', '2', '--gain', 'absmc.k2@1', '1', '2', '2'], '--gain absmc.k2@1: sets'),
    (['--gain', 'absmc.h', '1', '2', '2', '--gain', 'absmc.h', '1', '2', '2'], '--gain: the axis'),
    (['--map-axes', 'absmc.h', 'pulse'], '--map-axes: absmc.h is not swept')])
def test_sweep_command_bad_input_exits_2(extra, field, capsys):
    assert main(['sweep', str(PAPER), '--quiet', *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f'twolink sweep: error: {field}'), err


def test_sweep_of_any_gain_names_it_and_each_point_is_its_config_run(tmp_path, capsys):
    """
    --gain LAW.GAIN@JOINT: one joint's gain of a law the sweep runs, named in the report.

    Each point equals the config's run with that gain (and the other joint's as
    configured). Before, a sweep varied ABSMC's k2 alone.
    """
    rc = main(['sweep', str(PAPER), '--controller', 'pd_gravity', '--gain',
               'pd_gravity.kp@joint2', '10', '60', '2', '--duration', '0.5', '--settle', '0.25',
               '--quiet', '--workers', '1', '--json', '--out', str(tmp_path)])
    assert rc == 0
    report = json.loads(capsys.readouterr().out)
    assert report['gains'] == {'pd_gravity.kp@joint2': {'gain': 'pd_gravity.kp',
                                                        'joint': 'joint2'}}
    assert report['axes'] == {'pd_gravity.kp@joint2': [10.0, 60.0]}
    assert (tmp_path / 'sweep.png').stat().st_size > 0
    paper = load_scenario(PAPER)
    ctrl = paper.controller
    errors = []
    for point in report['points']:
        kp = (ctrl.law_gains['pd_gravity'].kp[0], point['pd_gravity.kp@joint2'])
        single = simulate(replace(paper, duration=0.5, plant=replace(paper.plant, substeps=1),
                                  controller=ctrl.with_gains('pd_gravity', kp=kp)), 'pd_gravity')
        after = single.t >= 0.25
        for j in (1, 2):
            assert point[f'max_err_{j}'] == pytest.approx(np.abs(single.e1[after, j - 1]).max(),
                                                          rel=0, abs=1e-9)
        errors.append(point['max_err_2'])
    assert errors[0] != errors[1]  # the gain acts


def test_sweep_over_what_a_real_arm_adds(capsys):
    """
    --latency and --noise as axes of the paper arm, --k2-joint on one joint's k2 alone.

    The nominal point is the batched sweep's; each axis changes the run.
    """
    from argparse import ArgumentParser
    from twolink_ros.cli import sweep
    common = ['--duration', '4', '--settle', '3', '--quiet', '--workers', '1', '--json']
    assert main(['sweep', str(PAPER), '--latency', '0', '4', '2', '--noise', '0', '1e-4', '2',
                 *common]) == 0
    points = json.loads(capsys.readouterr().out)['points']
    assert [(p['latency'], p['noise']) for p in points] == [
        (0, 0), (0, 1e-4), (4, 0), (4, 1e-4)]
    assert main(['sweep', str(PAPER), '--mass-scale', '1', '1', '1', *common]) == 0
    nominal = json.loads(capsys.readouterr().out)['points'][0]
    for key in ('max_err_1', 'max_err_2', 'rms_err_1', 'peak_tau_2'):
        assert points[0][key] == pytest.approx(nominal[key], rel=0, abs=1e-12), key
    assert points[2]['max_err_1'] != points[0]['max_err_1']  # each axis acts
    assert points[1]['max_err_1'] != points[0]['max_err_1']
    scenario = load_scenario(PAPER)
    parser = ArgumentParser()
    sweep.add_arguments(parser)
    args = parser.parse_args([str(PAPER), '--k2', '1', '3', '3', '--k2-joint', 'joint2'])
    _, _, lanes = sweep.build_grid(args, scenario)
    assert_array_equal(lanes.gains['absmc.k2'], [[10.0, 1.0], [10.0, 2.0], [10.0, 3.0]])


@pytest.mark.parametrize('values, message', [
    ({'mass_scale': 0.0}, r'^mass_scale: every value must be finite and > 0, got 0\.0$'),
    ({'gains': {'absmc.k2': -1.0}}, r'^absmc\.k2\[0\]: must be > 0, got -1\.0$'),
    ({'gains': {'smc.k': [1.0, float('nan'), 2.0]}}, r'^smc\.k\[0\]: must be finite, got nan$'),
    ({'gains': {'pd_gravity.kd': [[1.0, 2.0]] * 2 + [[1.0, 0.0]]}},
     r'^pd_gravity\.kd\[1\]: must be > 0, got 0\.0$'),
    ({'gains': {'absmc.phi_hat_limit': 0.0}}, r'^absmc\.phi_hat_limit: must be > 0, got 0\.0$'),
    ({'gains': {'absmc.h': 1e-6}}, r'^absmc gains: M of eq\. \(56\) must be positive definite'),
    ({'gains': {'smc.kk': 1.0}}, r"^gains: smc has no gain 'kk' \(its gains: lam, k, "
                                 r'boundary_layer\)$'),
    ({'gains': {'lqr.k': 1.0}}, r"^gains: 'lqr\.k' is no gain of a law"),
    ({'viscous_scale': -0.1}, r'^viscous_scale: every value must be finite and >= 0, got -0\.1$'),
    ({'coulomb_scale': float('nan')}, r'^coulomb_scale: every value must be finite and >= 0, '
                                      r'got nan$'),
    ({'pulse_amplitude': [1.0, 2.0, 3.0]}, r'^pulse_amplitude: cannot fit shape \(3,\) to '
                                           r'\(3, 2\)$')])
def test_bad_lanes_raise_config_error_naming_the_field(paper, values, message):
    """One line: the field, what it must be and the first bad value (or the shape)."""
    with pytest.raises(ConfigError, match=message):
        Lanes.like(paper, 3, **values)


@pytest.mark.parametrize('field, value, message', [
    ('gains', {'absmc.k2': [1.0, 2.0]}, r'^absmc\.k2: expected 3 or \(3, 2\) values \(lanes, '
                                        r'joints\), got shape \(2,\)$'),
    ('gains', {'absmc.k2': np.ones((3, 3))}, r'^absmc\.k2: expected 3 or \(3, 2\) values'),
    ('gains', {'absmc.phi_hat_limit': np.ones((3, 2))},
     r'^absmc\.phi_hat_limit: expected 3 values \(one per lane\), got shape \(3, 2\)$'),
    ('pulse_amplitude', np.zeros(3), r'^pulse_amplitude: expected \(3, joints\) finite values, '
                                     r'got shape \(3,\)$'),
    ('pulse_amplitude', np.full((3, 2), np.inf),
     r'^pulse_amplitude: expected \(3, joints\) finite')])
def test_lanes_of_the_wrong_shape_name_the_field(paper, field, value, message):
    """Lanes built directly: every field has B values (pulse amplitudes B x joints), finite."""
    fields = {name: getattr(Lanes.like(paper, 3), name) for name in LANE_FIELDS}
    with pytest.raises(ConfigError, match=message):
        Lanes(**{**fields, field: value})


def test_bad_run_arguments_raise_config_error(paper):
    lanes = Lanes.like(paper, 1)
    with pytest.raises(ConfigError):
        simulate_batch(paper, lanes, controller='lqr')
    with pytest.raises(ConfigError):
        simulate_batch(paper, lanes, substeps=0)
    with pytest.raises(ConfigError):
        Lanes.like(paper, 1, stiffness=2.0)


# --- every feature, batch against simulate ---------------------------------------------------
#
# Each case is a short run (0.12 s, one RK4 substep) of two lanes that differ in mass
# scale, friction, k2 and pulse amplitude; the batch must equal ``simulate`` of each
# lane's scenario to 1e-9 in every recorded series.

_PROFILES = {
    'pulse': lambda: Pulse(start=0.02, width=0.04, amplitude=(0.6, -0.4)),
    'impulse': lambda: Impulse(time=0.03, width=0.01, area=(0.02, -0.01)),
    'step': lambda: Step(start=0.02, amplitude=(0.2, 0.1)),
    'sine': lambda: Sine(start=0.01, amplitude=(0.6, -0.5), frequency=40.0),
    'noise': lambda: Noise(std=(0.4, 0.3), seed=3),
}
DISTURBANCES = [(where, kind) for where in ('torque', 'tip') for kind in _PROFILES]
FEATURES = [(law, gravity, where, profile, projection, saturation)
            for law in LAWS for gravity in (True, False)
            for where, profile in DISTURBANCES
            for projection in ((False, True) if LAWS[law].project else (False,))
            for saturation in (False, True)]


SATURATING = {'stsmc': (0.3, 0.05)}  # torque limits [N m] the law hits early in the run
PHI_LIMIT = 0.005  # [N m], a phi_hat bound the estimate reaches in every case


def _feature_scenario(paper, law, gravity, where, profile, projection, saturation):
    """Return the paper scenario, 0.12 s from off the reference, with one disturbance profile."""
    ctrl = paper.controller
    ctrl = replace(ctrl.with_gains('absmc', phi_hat_limit=PHI_LIMIT if projection else 50.0),
                   kind=law, gravity_compensation=gravity,
                   torque_limit=SATURATING.get(law, (1.0, 0.4)) if saturation else (50.0, 50.0))
    value = _PROFILES[profile]()
    field = {Pulse: 'pulse', Impulse: 'impulse', Step: 'step', Sine: 'sine', Noise: 'noise'}[
        type(value)]
    quiet = DisturbanceConfig()
    dist = replace(quiet, **{where: replace(getattr(quiet, where), **{field: value})})
    # Friction differs per joint, so a coefficient taken from the other joint shows.
    plant = replace(paper.plant, substeps=1, initial_position=(0.6, -0.4),
                    initial_velocity=(0.3, -0.2), tip_force=(0.0, 0.0),
                    friction=Friction((0.02, 0.03), (0.01, 0.015)))
    # A different reference per joint, so a component taken from the other joint shows.
    reference = SineReference(amplitude=(0.5, 0.3), frequency=(1.0, 2.0), phase=(0.0, 0.5),
                              offset=(0.1, -0.2))
    return replace(paper, duration=0.12, plant=plant, controller=ctrl, disturbance=dist,
                   reference=reference)


@pytest.mark.parametrize('law, gravity, where, profile, projection, saturation', FEATURES)
def test_every_feature_batch_equals_simulate(paper, law, gravity, where, profile, projection,
                                             saturation):
    sc = _feature_scenario(paper, law, gravity, where, profile, projection, saturation)
    pulse = sc.disturbance.torque.pulse.amplitude
    lanes = Lanes.like(sc, 2, mass_scale=[1.0, 1.3], viscous_scale=[1.0, 2.0],
                       coulomb_scale=[0.5, 1.5], gains={'absmc.k2': [10.0, 4.0]},
                       pulse_amplitude=[pulse, np.asarray(pulse) * 0.5])
    batch = simulate_batch(sc, lanes, record=True, settle=0.05)
    for i in range(len(lanes)):
        single = simulate(lanes.scenario(sc, i))
        for name in ('q', 'v', 'tau', 'phi_hat', 'e1'):
            assert_allclose(batch.series[name][:, i], getattr(single, name), rtol=0.0,
                            atol=1e-9, err_msg=f'lane {i} {name}')
        assert_allclose(batch.phi_hat_final[i], single.phi_hat[-1], rtol=0.0, atol=1e-9)
        limit = np.asarray(sc.controller.torque_limit)
        at_limit = np.isclose(np.abs(single.tau), limit).any()
        assert at_limit == saturation, 'the case must (not) saturate'
        if law == 'absmc':
            clipped = np.isclose(np.abs(single.phi_hat), PHI_LIMIT).any()
            assert clipped == projection, 'the case must (not) project phi_hat'
    # The feature is felt: the disturbance moves the state (against a quiet run).
    quiet = simulate(replace(lanes.scenario(sc, 0), disturbance=DisturbanceConfig()))
    assert np.abs(quiet.q - simulate(lanes.scenario(sc, 0)).q).max() > 1e-7


def _each_gain_alone(scenario, law):
    """
    Return lanes of ``scenario``: lane 0 its own gains, then one lane per gain of ``law``.

    Lane g + 1 has gain g of the law's gains dataclass changed alone, by another factor
    on each joint (so that a joint's value taken from another joint shows); a gain of
    one value a hundredth (ABSMC's projection bound: 0.5 N m of 50, which phi_hat reaches).
    """
    base = scenario.controller.law_gains[law]
    names = [f.name for f in fields(base)]
    gains = {}
    for g, name in enumerate(names):
        value = np.asarray(getattr(base, name), dtype=float)
        factors = np.ones((len(names) + 1,) + value.shape)
        factors[g + 1] = np.linspace(0.6, 1.5, value.size).reshape(value.shape) if value.ndim \
            else 0.01
        gains[f'{law}.{name}'] = factors * value
    return Lanes.like(scenario, len(names) + 1, gains=gains), names


@pytest.mark.parametrize('law', list(LAWS))
def test_every_gain_of_every_law_is_its_own_per_lane_and_joint(paper, law):
    """
    Any gain of any law varies per lane and per joint: each lane is its ``simulate``.

    Both loops (the paper arm's closed form, an arm of a URDF by Pinocchio over the
    lanes, its joints stacked); every gain acts in the case (its lane differs from the
    configured one). Before, a lane could vary ABSMC's k2 only.
    """
    sc = _feature_scenario(paper, law, True, 'torque', 'step', False, False)
    ref = sc.reference.sample(0.0)  # 0.1 rad off: SMC's s enters its boundary layer
    sc = replace(sc, plant=replace(sc.plant, initial_position=tuple(np.add(ref.q, 0.1)),
                                   initial_velocity=tuple(ref.v)))
    lanes, names = _each_gain_alone(sc, law)
    for scenario in (sc, through_urdf(sc)):
        result = simulate_batch(scenario, lanes, record=True, settle=0.05)
        for i in range(len(lanes)):
            single = lanes.scenario(scenario, i)
            for key, values in lanes.gains.items():
                assert_array_equal(getattr(single.controller.law_gains[law],
                                           key.split('.')[1]), values[i])
            single = simulate(single)
            for name in ('q', 'tau', 'phi_hat'):
                assert_allclose(result.series[name][:, i], getattr(single, name), rtol=0,
                                atol=1e-9, err_msg=f'{law} lane {i} {name}')
        for g, name in enumerate(names):
            assert np.abs(result.series['tau'][:, g + 1] - result.series['tau'][:, 0]).max() \
                > 1e-6, f'{law}.{name} does not act'


def test_pulse_adds_to_the_other_torque_disturbances_per_joint(paper):
    """A torque pulse over a step (both different per joint): the batch equals simulate."""
    sc = _feature_scenario(paper, 'absmc', True, 'torque', 'pulse', False, False)
    torque = replace(sc.disturbance.torque, step=Step(start=0.01, amplitude=(0.2, -0.1)))
    sc = replace(sc, disturbance=replace(sc.disturbance, torque=torque))
    pulse = np.asarray(torque.pulse.amplitude)
    lanes = Lanes.like(sc, 2, pulse_amplitude=[pulse, pulse * 0.5])
    batch = simulate_batch(sc, lanes, record=True, settle=0.05)
    for i in range(len(lanes)):
        single = simulate(lanes.scenario(sc, i))
        assert_allclose(batch.series['q'][:, i], single.q, rtol=0.0, atol=1e-9,
                        err_msg=f'lane {i}')


def test_convergence_time_when_only_the_first_or_all_but_the_last_step_is_outside(paper):
    """
    convergence_time at both ends of the run, as ``metrics.convergence_time``.

    Joint 1 starts 0.05 rad off and its error decays: a tolerance just below |e(0)| gives
    t(1), one between the last two errors gives t(n - 1).
    """
    sc = replace(paper, duration=0.1, plant=replace(paper.plant, initial_position=(0.05, -0.04)))
    lanes = Lanes.like(sc, 1)
    e = np.abs(simulate_batch(sc, lanes, record=True).series['e1'][:, 0, 0])
    t = _t_of(sc)
    assert e[0] > e[1:].max() and e[-1] < e[-2]  # the case: first step the largest, decaying
    for tol, expected in (((e[0] + e[1:].max()) / 2, t[1]), ((e[-1] + e[-2]) / 2, t[-1])):
        run = simulate_batch(sc, lanes, tolerance=tol, record=True)
        assert run.convergence_time[0, 0] == expected == convergence_time(
            t, run.series['e1'][:, 0, 0], tol)


def test_a_settle_time_after_the_run_gives_nan_after_settle_metrics_of_each_joint(paper):
    """No step after ``settle``: both after-settle metrics are NaN, still one per joint."""
    sc = replace(paper, duration=0.02)
    res = simulate_batch(sc, Lanes.like(sc, 3, gains={'absmc.k2': [5.0, 10.0, 20.0]}), settle=1.0)
    for name in ('max_error_after_settle', 'rms_error_after_settle'):
        value = getattr(res, name)
        assert value.shape == (3, 2) and np.isnan(value).all(), name
    assert np.isfinite(res.max_abs_error).all()


def test_batch_progress_every_200_steps(paper):
    """progress(k, n) is called at k = 0, 200, 400, ... with n the number of steps."""
    sc = replace(paper, duration=0.45)
    calls = []
    simulate_batch(sc, Lanes.like(sc, 1), progress=lambda k, n: calls.append((k, n)))
    assert calls == [(0, 451), (200, 451), (400, 451)]


def _t_of(sc):
    """Stamps [s] of the steps of ``sc``, as the batch stamps them."""
    return np.arange(sc.steps + 1) * sc.plant.period_ns * 1e-9


def test_batch_metrics_have_one_row_per_lane_and_one_column_per_joint(paper):
    """Every metric is (B, 2) but ``finite`` (B,); the series (n, B, 2) with ``t`` (n,)."""
    sc = replace(paper, duration=0.05)
    res = simulate_batch(sc, Lanes.like(sc, 3, gains={'absmc.k2': [5.0, 10.0, 20.0]}),
                         record=True, settle=0.02)
    for name in ('max_abs_error', 'max_error_after_settle', 'rms_error_after_settle',
                 'convergence_time', 'peak_torque', 'saturated_fraction', 'torque_variation',
                 'phi_hat_final'):
        assert getattr(res, name).shape == (3, 2), name
    assert res.finite.shape == (3,) and res.finite.all()
    assert res.series['t'].shape == (sc.steps + 1,)
    for name in ('q', 'v', 'tau', 'phi_hat', 'e1'):
        assert res.series[name].shape == (sc.steps + 1, 3, 2), name


def test_tracking_ok_needs_a_finite_state_and_both_joints_within_the_threshold(paper):
    """tracking_ok: finite, and max |e1| after settle <= threshold on both joints."""
    res = simulate_batch(replace(paper, duration=0.01), Lanes.like(paper, 4), settle=0.0)
    res.max_error_after_settle = np.array([[0.01, 0.02], [0.03, 0.01], [0.02, 0.02],
                                           [np.nan, 0.0]])
    res.finite = np.array([True, True, False, True])
    assert_array_equal(res.tracking_ok(0.02), [True, False, False, False])
    assert res.env_steps == 4 * res.steps == 40


def test_batch_defaults(paper):
    """Settle 3 s, tolerance 5 mrad, no series kept; the scenario's substeps."""
    res = simulate_batch(replace(paper, duration=0.01), Lanes.like(paper, 2))
    assert (res.settle, res.tolerance, res.series, res.substeps) == (
        3.0, 0.005, {}, paper.plant.substeps)


def test_bad_batch_arguments_named(paper):
    """One line naming the argument: unknown law, substeps, a pulse shorter than a period."""
    lanes = Lanes.like(paper, 1)
    with pytest.raises(ConfigError, match=r"^controller: must be one of \[.*\], got 'lqr'$"):
        simulate_batch(paper, lanes, controller='lqr')
    with pytest.raises(ConfigError, match=r'^substeps: must be an integer >= 1, got 0$'):
        simulate_batch(paper, lanes, substeps=0)
    # The scenario's own pulse is off (the scenario checks only active ones); the lanes
    # give it an amplitude.
    torque = paper.disturbance.torque
    for width, ok in ((0.0009, False), (0.001, True), (0.0015, True)):
        sc = replace(paper, duration=0.01, disturbance=replace(paper.disturbance, torque=replace(
            torque, pulse=replace(torque.pulse, width=width, amplitude=(0.0, 0.0)))))
        lanes = Lanes.like(sc, 1, pulse_amplitude=0.5)
        if ok:
            simulate_batch(sc, lanes)
        else:
            with pytest.raises(ConfigError, match=r'^disturbance\.torque\.pulse\.width: '
                                                  r'0\.0009 s is shorter than the control '
                                                  r'period and would not be seen$'):
                simulate_batch(sc, lanes)


def test_gravity_compensation_changes_the_batch(paper):
    """Without compensation the law drops g(q) (the lanes above start off q = 0)."""
    on = _feature_scenario(paper, 'computed_torque', True, 'torque', 'step', False, False)
    off = replace(on, controller=replace(on.controller, gravity_compensation=False))
    lanes = Lanes.like(on, 1)
    a = simulate_batch(on, lanes, record=True).series['tau']
    b = simulate_batch(off, lanes, record=True).series['tau']
    assert np.abs(a - b).max() > 0.1


def test_sweep_command_takes_the_registered_stsmc(tmp_path, capsys):
    """``twolink sweep --controller stsmc``: a law added through the registry sweeps."""
    rc = main(['sweep', str(PAPER), '--controller', 'stsmc', '--mass-scale', '0.9', '1.1', '2',
               '--duration', '0.5', '--settle', '0.3', '--out', str(tmp_path), '--quiet',
               '--workers', '1'])
    assert rc == 0
    assert 'tracking ok at 2 of 2 points' in capsys.readouterr().out
    report = json.loads((tmp_path / 'sweep.json').read_text())
    assert report['controller'] == 'stsmc'


# --- an arm of a URDF: its lanes together (Pinocchio over lanes), or one by one ----------------

TWOLINK_URDF = str(PAPER.parents[1] / 'urdf' / 'twolink.urdf')
RESULT_FIELDS = ('max_abs_error', 'max_error_after_settle', 'rms_error_after_settle',
                 'convergence_time', 'peak_torque', 'saturated_fraction', 'torque_variation',
                 'phi_hat_final', 'finite')


def through_urdf(scenario):
    """Return ``scenario`` with plant and controller model from urdf/twolink.urdf."""
    arm = UrdfArm(TWOLINK_URDF, scenario.joints, gravity=(9.81, 0.0, 0.0))
    return replace(scenario, plant=replace(scenario.plant, urdf_arm=arm),
                   controller=replace(scenario.controller, urdf_arm=arm))


def test_lanes_of_a_urdf_arm_equal_the_batched_closed_form(short, lanes, absmc_runs):
    """
    Run urdf/twolink.urdf's lanes together: the batched closed form's results to 1e-9.

    Pinocchio over the lanes (``_ArmLoop``): the metrics and the series (every law runs
    through the same ``control_step``, so ABSMC stands for them); two chunks give the
    same.
    """
    urdf = through_urdf(short)
    assert not batch.lane_by_lane(urdf) and not batch.lane_by_lane(short)
    assert batch._loop_of(urdf) is batch._ArmLoop
    closed = absmc_runs[0]
    lane_by_lane = simulate_batch(urdf, lanes, record=True, settle=SETTLE)
    for name in RESULT_FIELDS:
        assert_allclose(getattr(lane_by_lane, name), getattr(closed, name), rtol=0, atol=1e-9,
                        err_msg=name)
    for name in batch.SERIES:
        assert lane_by_lane.series[name].shape == (901, 4, 2)
        assert_allclose(lane_by_lane.series[name], closed.series[name], rtol=0, atol=1e-9,
                        err_msg=name)
    assert np.abs(closed.peak_torque).max() > 0 and closed.saturated_fraction.any()
    two = batch.joined([simulate_batch(urdf, lanes.take(slice(a, b)), settle=SETTLE)
                        for a, b in batch.chunk_bounds(2, 1)], lanes.take(slice(0, 2)))
    for name in RESULT_FIELDS:
        assert_array_equal(getattr(two, name), getattr(lane_by_lane, name)[:2], err_msg=name)


@pytest.mark.parametrize('change', ['engine mujoco', 'sensor and actuator stages'])
def test_mujoco_and_staged_lanes_run_one_by_one_as_simulate(short, lanes, change):
    """A sweep of the MuJoCo plant, or of one behind stages: each lane is its simulate."""
    plant = (replace(short.plant, engine='mujoco') if change == 'engine mujoco' else
             replace(short.plant, sensor=Sensor(counts_per_revolution=8192),
                     actuator=Actuator(latency=2)))
    if plant.engine == 'mujoco':
        pytest.importorskip('mujoco')
    scenario = replace(short, plant=plant)
    assert batch.lane_by_lane(scenario)
    two = lanes.take(slice(0, 2))
    result = simulate_batch(scenario, two, record=True, settle=SETTLE)
    for i in range(2):
        single = simulate(two.scenario(scenario, i))
        assert_array_equal(result.series['q'][:, i], single.q)
        assert_array_equal(result.max_abs_error[i], np.abs(single.e1).max(axis=0))


def test_lanes_of_latency_and_noise_are_their_simulate_and_change_it(short, lanes):
    """
    Latency and position noise per lane (the margin axes) make lanes run one by one.

    The nominal scenario's lanes then each equal its own ``simulate``, and each field acts.
    """
    two = lanes.take(slice(0, 2))
    staged = Lanes(**{name: getattr(two, name) for name in batch.LANE_FIELDS
                      if name not in batch.REAL_ARM_FIELDS},
                   latency=[0, 3], position_noise=[1e-3, 0.0])
    assert staged.real_arm and not two.real_arm
    assert batch.lane_by_lane(short, staged) and not batch.lane_by_lane(short, two)
    result = simulate_batch(short, staged, record=True, settle=SETTLE)
    nominal = simulate_batch(short, two, record=True, settle=SETTLE)
    for i in range(2):
        single = simulate(staged.scenario(short, i))
        assert single.q.shape == (901, 2)
        assert_array_equal(result.series['q'][:, i], single.q)
        assert not np.array_equal(single.q, nominal.series['q'][:, i])  # it acts
    assert staged.scenario(short, 1).plant.actuator.latency == 3
    assert staged.scenario(short, 0).plant.sensor.position_noise == 1e-3


def test_lanes_refuse_what_their_plant_cannot_simulate(short, lanes):
    """A payload on the RK4 plant, a fraction of a period: one line before any lane runs."""
    fields = {name: getattr(lanes, name) for name in batch.LANE_FIELDS
              if name not in batch.REAL_ARM_FIELDS}
    with pytest.raises(ConfigError, match='payload.mass: needs engine: mujoco'):
        simulate_batch(short, Lanes(**fields, payload_mass=[0.0, 0.0, 1.0, 0.0]))
    with pytest.raises(ConfigError, match='latency: every value must be a whole number'):
        Lanes(**fields, latency=[0.0, 0.5, 1.0, 2.0])
    with pytest.raises(ConfigError, match='position_noise: every value must be finite'):
        Lanes(**fields, position_noise=[0.0, -1.0, 1.0, 2.0])


def test_a_paper_plant_under_a_urdf_model_runs_lane_by_lane(short, lanes, absmc_runs):
    """The two kinds of arm mixed: the lanes one by one through ``closed_loop``, to 1e-9."""
    urdf = through_urdf(short)
    mixed = replace(short, controller=urdf.controller)
    assert batch.lane_by_lane(mixed) and batch._loop_of(mixed) is batch._LaneLoop
    one_by_one = simulate_batch(mixed, lanes.take(slice(0, 2)), settle=SETTLE)
    for name in RESULT_FIELDS:
        assert_allclose(getattr(one_by_one, name), getattr(absmc_runs[0], name)[:2], rtol=0,
                        atol=1e-9, err_msg=name)


@pytest.fixture(scope='module')
def panda_short():
    """Cut the Panda scenario to 0.6 s, pulse at 0.3 s, 2 substeps."""
    panda = load_scenario(PAPER.parent / 'panda.yaml')
    torque = panda.disturbance.torque
    torque = replace(torque, pulse=replace(torque.pulse, start=0.3, width=0.1))
    return replace(panda, duration=0.6, disturbance=replace(panda.disturbance, torque=torque))


@pytest.mark.parametrize('kind', ['absmc', 'pd_gravity', 'stsmc'])
def test_panda_lanes_advance_together_and_equal_simulate(panda_short, kind):
    """
    Seven joints, every lane field varied, a tip force: each lane is ``simulate`` to 1e-9.

    The lanes advance together (``_ArmLoop``), not one by one; pd_gravity stands for
    the laws without a state (gravity only from the model), stsmc for B times its state
    and for a model without gravity compensation. Every use of the model over the lanes
    (``_ArmTerms``: B x, B^-1 s, B a + C dq + g, g) is then each lane's.
    """
    sc = replace(panda_short, plant=replace(panda_short.plant, tip_force=(1.0, -2.0, 3.0)),
                 controller=replace(panda_short.controller.with_gains(
                     'pd_gravity', kp=(30.0,) * 7, kd=(3.0,) * 7).with_gains(
                     'stsmc', lam=(5.0,) * 7, alpha=(15.0,) * 7, beta=(200.0,) * 7),
                     gravity_compensation=kind != 'stsmc'))
    lanes = Lanes.like(sc, 3, mass_scale=[1.0, 0.6, 1.8], viscous_scale=[1.0, 3.0, 0.0],
                       coulomb_scale=[1.0, 0.0, 2.0],
                       gains={'absmc.k2': [10.0, 4.0, 30.0], 'pd_gravity.kp': [30.0, 20.0, 45.0],
                              'stsmc.alpha': [[15.0] * 7, [10.0] * 7, np.linspace(8, 30, 7)]},
                       pulse_amplitude=[[0.5] * 7, [-1.0] * 7, [0.0] * 7])
    assert batch._loop_of(sc) is batch._ArmLoop
    result = simulate_batch(sc, lanes, controller=kind, record=True, settle=0.2)
    assert result.series['q'].shape == (601, 3, 7)
    for i in range(len(lanes)):
        single = simulate(lanes.scenario(sc, i), kind)
        for name in ('q', 'v', 'tau', 'phi_hat', 'e1'):
            assert_allclose(result.series[name][:, i], getattr(single, name), rtol=0.0,
                            atol=1e-9, err_msg=f'{kind} lane {i} {name}')
    assert result.finite.all()


def test_a_diverging_lane_of_a_urdf_arm_is_flagged_as_batched(paper):
    """The state going non-finite ends that lane's run: the rest is NaN, as in the batch."""
    sc = replace(paper, duration=1.0)
    sc = replace(sc, controller=replace(sc.controller, torque_limit=(1e12, 1e12)))
    lanes = Lanes.like(paper, 2, mass_scale=[1.0, 100.0])
    closed = simulate_batch(sc, lanes, substeps=2, settle=0.5)
    urdf = simulate_batch(through_urdf(sc), lanes, substeps=2, settle=0.5)
    assert_array_equal(urdf.finite, [True, False])
    assert_array_equal(urdf.tracking_ok(0.05), closed.tracking_ok(0.05))
    assert np.all(np.isinf(urdf.convergence_time[1]))
    assert_allclose(urdf.max_abs_error[0], closed.max_abs_error[0], rtol=0, atol=1e-9)


def test_lanes_must_have_a_pulse_amplitude_per_joint_of_the_arm(paper):
    """Lanes of two joints on a seven-joint arm: one line, before anything runs."""
    panda = load_scenario(PAPER.parent / 'panda.yaml')
    with pytest.raises(ConfigError, match=r'^pulse_amplitude: expected 7 values per lane'):
        simulate_batch(panda, Lanes.like(paper, 2), duration=0.01)
    assert Lanes.like(panda, 2, pulse_amplitude=0.3).pulse_amplitude.shape == (2, 7)


def test_a_k2_per_joint_per_lane_is_each_lanes_simulate(short):
    """
    Lanes of k2 (B, joints): each lane runs its own k2 on each joint, as its `simulate`.

    Both loops: the paper arm's closed form and an arm of a URDF (Pinocchio over lanes).
    """
    lanes = Lanes.like(short, 2, gains={'absmc.k2': [[2.0, 20.0], [20.0, 2.0]]})
    for scenario in (short, through_urdf(short)):
        result = simulate_batch(scenario, lanes, record=True, settle=SETTLE)
        for i in range(2):
            single = lanes.scenario(scenario, i)
            assert single.controller.law_gains['absmc'].k2 == tuple(lanes.gains['absmc.k2'][i])
            single = simulate(single)
            for name in ('phi_hat', 'q', 'tau'):
                assert_allclose(result.series[name][:, i], getattr(single, name), rtol=0,
                                atol=1e-9, err_msg=name)
        assert np.abs(result.series['phi_hat'][:, 0] - result.series['phi_hat'][:, 1]).max() > 0
