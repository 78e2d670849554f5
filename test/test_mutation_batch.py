"""
What the mutation runs of core/batch.py found untested (docs/MUTATION.md, issue 25).

The lanes' gains of any law ('law.gain'), their checks and messages, the run's checks
(``checked_run``) and the lanes of an arm of a URDF (the law stacked over the joints,
the controller's model as Pinocchio operators over the lanes); then the paper lanes'
loop, the metrics, the chunks of a sweep and the lanes run one by one.
"""

import dataclasses
from pathlib import Path

import numpy as np
from numpy.testing import assert_allclose, assert_array_equal
import pytest
from twolink_ros.core import batch
from twolink_ros.core.batch import Lanes, simulate_batch
from twolink_ros.core.controllers import LAWS
from twolink_ros.core.errors import ConfigError
from twolink_ros.core.metrics import convergence_time
from twolink_ros.core.model import UrdfArm
from twolink_ros.core.simulation import simulate
from twolink_ros.formats.params_file import load_scenario

PAPER = Path(__file__).resolve().parents[1] / 'config' / 'paper.yaml'
RESULT_FIELDS = ('max_abs_error', 'max_error_after_settle', 'rms_error_after_settle',
                 'convergence_time', 'peak_torque', 'saturated_fraction', 'torque_variation',
                 'phi_hat_final', 'finite')


@pytest.fixture(scope='module')
def paper():
    return load_scenario(PAPER)


def _fields(size: int, **changes) -> dict:
    """Return the four required fields of ``size`` neutral lanes of two joints, changed."""
    fields = {'mass_scale': np.ones(size), 'pulse_amplitude': np.zeros((size, 2)),
              'viscous_scale': np.ones(size), 'coulomb_scale': np.ones(size)}
    return {**fields, **changes}


def test_lanes_are_frozen(paper):
    """Lanes are checked when built (and their gains by ``like``): a field set later skips it."""
    lanes = Lanes.like(paper, 2)
    with pytest.raises(dataclasses.FrozenInstanceError):
        lanes.gains = {'absmc.k2': np.zeros((2, 2))}


def test_lanes_built_without_gains_vary_none():
    """The gains field may be left out: no gain varies (not a TypeError)."""
    lanes = Lanes(**_fields(2))
    assert lanes.gains == {} and len(lanes) == 2


def test_a_gain_of_no_law_names_the_laws(paper):
    """The whole line: the key and the laws whose gains a lane may vary."""
    with pytest.raises(ConfigError) as err:
        Lanes.like(paper, 1, gains={'lqr.k': 1.0})
    assert str(err.value) == (f"gains: 'lqr.k' is no gain of a law (law.gain, a law of "
                              f'{sorted(LAWS)})')


def test_a_lane_field_of_the_wrong_size_is_one_line():
    """Every field has one value per lane: the field, the count and the shape given."""
    with pytest.raises(ConfigError) as err:
        Lanes(**_fields(2, viscous_scale=[1.0]))
    assert str(err.value) == 'viscous_scale: expected 2 values, got shape (1,)'


def test_a_latency_of_no_whole_period_names_the_first_such_value():
    """1 is whole (and odd), 2.5 is not: the message gives 2.5, the first not whole."""
    with pytest.raises(ConfigError) as err:
        Lanes(**_fields(3, latency=[1.0, 2.5, 0.5]))
    assert str(err.value) == ('latency: every value must be a whole number of control '
                              'periods, got 2.5')


def test_lanes_with_what_a_real_arm_adds_run_one_by_one(paper):
    """Lanes without latency, payload or noise advance together; with any, one by one."""
    assert not Lanes.like(paper, 2).real_arm
    assert batch._loop_of(paper, Lanes.like(paper, 2)) is batch._Loop
    for name in batch.REAL_ARM_FIELDS:
        lanes = Lanes(**_fields(2, **{name: [0.0, 1.0]}))
        assert lanes.real_arm is True, name
        assert batch._loop_of(paper, lanes) is batch._LaneLoop, name


def test_take_keeps_each_lanes_gains(paper):
    """A subset of the lanes (a chunk) has the gains of the lanes it takes."""
    lanes = Lanes.like(paper, 3, mass_scale=[1.0, 2.0, 3.0],
                       gains={'absmc.k2': [4.0, 5.0, 6.0], 'absmc.phi_hat_limit': [7.0, 8.0, 9.0]})
    part = lanes.take(slice(1, 3))
    assert_array_equal(part.mass_scale, [2.0, 3.0])
    assert sorted(part.gains) == ['absmc.k2', 'absmc.phi_hat_limit']
    assert_array_equal(part.gains['absmc.k2'], [[5.0, 5.0], [6.0, 6.0]])
    assert_array_equal(part.gains['absmc.phi_hat_limit'], [8.0, 9.0])


def test_lanes_of_other_joints_than_the_arms_are_one_line(paper):
    """Two joints of pulse amplitude per lane on a seven-joint arm: the whole line."""
    panda = load_scenario(PAPER.parent / 'panda.yaml')
    with pytest.raises(ConfigError) as err:
        simulate_batch(panda, Lanes.like(paper, 2), duration=0.01)
    assert str(err.value) == ('pulse_amplitude: expected 7 values per lane (one per joint '
                              'of the arm), got 2')


@pytest.mark.parametrize('kind', ['absmc', 'stsmc', 'pd_gravity'])
def test_one_lane_of_a_urdf_arm_is_its_simulate(kind):
    """
    A batch of one lane (a chunk of one) of the Panda: Pinocchio's algorithms over one column.

    Every use of the model (B x, B^-1 s, B a + C dq + g, g) at a mass scale not 1, so
    each reaches the one-column path of ``_over_lanes``.
    """
    panda = load_scenario(PAPER.parent / 'panda.yaml')
    sc = dataclasses.replace(panda, duration=0.05, plant=dataclasses.replace(
        panda.plant, substeps=1, tip_force=(1.0, -2.0, 3.0)))
    lanes = Lanes.like(sc, 1, mass_scale=1.4, viscous_scale=2.0, pulse_amplitude=0.0)
    assert batch._loop_of(sc, lanes) is batch._ArmLoop
    result = simulate_batch(sc, lanes, controller=kind, record=True, settle=0.02)
    single = simulate(lanes.scenario(sc, 0), kind)
    for name in ('q', 'v', 'tau', 'phi_hat', 'e1'):
        assert result.series[name].shape == (51, 1, 7)
        assert_allclose(result.series[name][:, 0], getattr(single, name), rtol=0.0, atol=1e-9,
                        err_msg=name)
    assert np.abs(result.series['tau']).max() > 0.1


def test_a_chunk_keeps_no_series_and_has_the_batchs_metrics(paper):
    """``run_chunk`` (a task of a sweep) records nothing: a chunk's memory does not grow."""
    sc = dataclasses.replace(paper, duration=0.05)
    lanes = Lanes.like(sc, 2, mass_scale=[1.0, 1.5])
    chunk = batch.run_chunk(sc, lanes, 'absmc', 1, 0.02, 0.005)
    assert chunk.series == {}
    whole = simulate_batch(sc, lanes, substeps=1, settle=0.02)
    for name in RESULT_FIELDS:
        assert_array_equal(getattr(chunk, name), getattr(whole, name), err_msg=name)


def test_a_urdf_plant_or_controller_model_takes_the_urdf_chunk(paper):
    """Lanes per chunk: the paper arm's unless plant or controller model is of a URDF."""
    arm = UrdfArm(str(PAPER.parents[1] / 'urdf' / 'twolink.urdf'), paper.joints)
    plant = dataclasses.replace(paper, plant=dataclasses.replace(paper.plant, urdf_arm=arm))
    model = dataclasses.replace(paper, controller=dataclasses.replace(paper.controller,
                                                                      urdf_arm=arm))
    assert batch.default_chunk(paper) == batch.DEFAULT_CHUNK['paper']
    for scenario in (plant, model):
        assert batch.of_a_urdf(scenario)
        assert batch.default_chunk(scenario) == batch.DEFAULT_CHUNK['urdf']


def test_chunks_are_at_most_chunk_lanes_in_order_and_as_even_as_can_be():
    """10 lanes by 4: three chunks (3, 4, 3); a whole count exactly; fewer lanes: one chunk."""
    assert batch.chunk_bounds(10, 4) == [(0, 3), (3, 7), (7, 10)]
    assert batch.chunk_bounds(8, 4) == [(0, 4), (4, 8)]
    assert batch.chunk_bounds(4, 2.0) == [(0, 2), (2, 4)]
    assert batch.chunk_bounds(1, 4) == [(0, 1)]
    for chunk in (0, 1.5, -2):
        with pytest.raises(ConfigError) as err:
            batch.chunk_bounds(4, chunk)
        assert str(err.value) == f'chunk: must be an integer >= 1, got {chunk}'


def _mixed(scenario):
    """Return ``scenario`` with its controller's model from urdf/twolink.urdf (lane by lane)."""
    arm = UrdfArm(str(PAPER.parents[1] / 'urdf' / 'twolink.urdf'), scenario.joints,
                  gravity=(9.81, 0.0, 0.0))
    mixed = dataclasses.replace(scenario, controller=dataclasses.replace(
        scenario.controller, urdf_arm=arm))
    assert batch._loop_of(mixed) is batch._LaneLoop
    return mixed


def test_a_diverging_lane_run_lane_by_lane_is_nan_from_where_it_diverged_as_batched(paper):
    """
    A lane that diverges at step 8 (mass scale 100, no torque bound), one by one.

    ``closed_loop`` refuses the non-finite state; the rest of the lane is NaN, as
    batched (the closed form's lanes: the same arm), and the other lane is its own.
    (At step 7, 1e238 rad/s, the two models' torques differ: not compared.)
    """
    sc = dataclasses.replace(paper, duration=0.03, controller=dataclasses.replace(
        paper.controller, torque_limit=(1e12, 1e12)))
    lanes = Lanes.like(paper, 2, mass_scale=[1.0, 100.0])
    one_by_one = simulate_batch(_mixed(sc), lanes, substeps=2, settle=0.01, record=True)
    batched = simulate_batch(sc, lanes, substeps=2, settle=0.01, record=True)
    assert_array_equal(one_by_one.finite, [True, False])
    for name in RESULT_FIELDS:
        assert_allclose(getattr(one_by_one, name)[0], getattr(batched, name)[0], rtol=0.0,
                        atol=1e-9, err_msg=name)
    for name in ('max_abs_error', 'rms_error_after_settle', 'phi_hat_final'):
        assert np.isnan(getattr(one_by_one, name)[1]).all(), name
    assert np.isinf(one_by_one.convergence_time[1]).all()
    assert_array_equal(one_by_one.series['t'], batched.series['t'])
    for name in ('q', 'v', 'e1'):
        assert np.isnan(one_by_one.series[name][8:, 1]).all(), name
        assert np.isnan(batched.series[name][8:, 1]).all(), name
        assert np.isfinite(one_by_one.series[name][:8, 1]).all(), name
        assert_allclose(one_by_one.series[name][:7], batched.series[name][:7], rtol=1e-9,
                        atol=1e-9, err_msg=name)


def test_progress_of_lanes_run_one_by_one_goes_through_the_run_once(paper):
    """Lane i's step k is at (i n + k) / B of the n steps: one pass, never back, below n."""
    sc = _mixed(dataclasses.replace(paper, duration=0.45))
    calls = []
    simulate_batch(sc, Lanes.like(sc, 2), progress=lambda k, n: calls.append((k, n)))
    assert calls == [(0, 451), (100, 451), (200, 451), (225, 451), (325, 451), (425, 451)]


def test_the_shared_inputs_are_made_once_per_window(paper, monkeypatch):
    """31 steps in windows of 7: five windows, each made once (not one per step)."""
    made = []
    shared = batch._Shared

    def counted(scenario, k0, k1):
        made.append((k0, k1))
        return shared(scenario, k0, k1)

    monkeypatch.setattr(batch, 'SHARED_WINDOW', 7)
    monkeypatch.setattr(batch, '_Shared', counted)
    simulate_batch(dataclasses.replace(paper, duration=0.03), Lanes.like(paper, 1))
    assert made == [(0, 7), (7, 14), (14, 21), (21, 28), (28, 31)]


def test_a_urdf_lane_is_finite_only_with_both_positions_and_velocities_finite():
    """A lane whose velocity overflowed first (its position still finite) is not finite."""
    q = np.zeros((2, 3))
    v = np.array([[0.0, np.inf, 0.0], [0.0, 0.0, np.nan]])
    q[1, 0] = np.inf
    assert_array_equal(batch._UrdfLanes(q, v, None, 1).finite(), [False, False, False])
    assert_array_equal(batch._UrdfLanes(np.zeros((2, 3)), v, None, 1).finite(),
                       [True, False, False])


def test_a_lane_run_lane_by_lane_whose_velocity_alone_overflowed_is_not_finite(
        paper, monkeypatch):
    """
    The lane's plant (the real one) has its velocity overflow at step 5, its position not.

    RK4 can do so (only the last stage's acceleration infinite); the controller refuses
    the state and the lane is not finite, as ``_PaperLanes.finite`` flags it batched.
    """
    make_plant = batch.make_plant

    class Overflowing:
        def __init__(self, plant):
            self.plant, self.steps = plant, 0

        def __getattr__(self, name):
            return getattr(self.plant, name)

        def step(self, *args):
            self.plant.step(*args)
            self.steps += 1
            if self.steps == 5:
                self.plant.x[2] = np.inf  # (q1, q2, dq1, dq2)

    monkeypatch.setattr(batch, 'make_plant', lambda config: Overflowing(make_plant(config)))
    result = simulate_batch(_mixed(dataclasses.replace(paper, duration=0.02)),
                            Lanes.like(paper, 1), record=True)
    assert np.isfinite(result.series['q'][:, 0]).all(axis=1).tolist() == [True] * 5 + [False] * 16
    assert_array_equal(result.finite, [False])


def test_an_error_of_exactly_the_tolerance_is_outside_it(paper):
    """|e1| = tolerance is not below it: convergence comes a step later, as in ``metrics``."""
    sc = dataclasses.replace(paper, duration=0.1, plant=dataclasses.replace(
        paper.plant, initial_position=(0.05, -0.04)))
    lanes = Lanes.like(sc, 1)
    e = np.abs(simulate_batch(sc, lanes, record=True).series['e1'][:, 0, 0])
    j = 10
    assert e[j] > e[j + 1:].max()  # the case: no later error as large
    run = simulate_batch(sc, lanes, tolerance=float(e[j]), record=True)
    assert run.convergence_time[0, 0] == run.series['t'][j + 1] == convergence_time(
        run.series['t'], run.series['e1'][:, 0, 0], e[j])
