"""
core/real_arm.py in its words and at its edges.

What a mutation run found no test pinned (docs/MUTATION.md lists the mutants each test
kills).
"""

from dataclasses import replace
import math

import numpy as np
import pytest
from support import ROOT
from twolink_ros.core.errors import ConfigError
from twolink_ros.core.model import ArmParameters
from twolink_ros.core.plant import make_plant
from twolink_ros.core.real_arm import (Actuator, ArmPhysics, dry_friction, lag_factor,
                                       load_arm_data, Sensor, SensorStage)
from twolink_ros.formats.params_file import load_scenario


@pytest.mark.parametrize('changes, message', [
    ({'stribeck_velocity': 0.0}, 'friction.stribeck_velocity: must be > 0, got 0.0'),
    ({'payload_mass': -1.0}, 'payload.mass: must be >= 0, got -1.0'),
    ({'payload_com': (0.0, 0.0)}, 'payload.com: expected 3 values, got 2'),
    # Named by its parameter (it said static_friction[0], a name no file has).
    ({'static_friction': (-1.0,)}, 'friction.static[0]: must be >= 0, got -1.0'),
])
def test_arm_physics_errors_name_the_field(changes, message):
    with pytest.raises(ConfigError) as err:
        ArmPhysics(**changes)
    assert str(err.value) == message


def test_static_friction_per_joint_and_at_least_the_coulomb_friction():
    with pytest.raises(ConfigError) as err:
        ArmPhysics(static_friction=(1.0, 2.0, 3.0)).sized(2, (0.1, 0.1))
    assert str(err.value) == 'friction.static: expected 1 or 2 values (one per joint), got 3'
    # Equal to the Coulomb friction: a flat Stribeck curve, accepted.
    assert ArmPhysics(static_friction=(0.5,)).sized(2, (0.5, 0.1)).static_friction == (0.5, 0.5)


def test_payload_com_is_a_tuple_of_three_floats():
    com = ArmPhysics(payload_com=[0, 0, 1]).payload_com
    assert com == (0.0, 0.0, 1.0) and type(com) is tuple and type(com[2]) is float


def test_payload_is_a_sphere_of_2_cm_at_its_centre_of_mass():
    """The B(q) of MuJoCo gains m Jc^T Jc + 2/5 m r^2 (r = 0.02 m) about the joints' axis."""
    mujoco = pytest.importorskip('mujoco')
    base = replace(load_scenario(ROOT / 'config' / 'paper.yaml').plant, engine='mujoco')
    mass, c, q = 0.2, 0.05, np.array([0.3, -0.4])
    inertias = []
    for physics in (ArmPhysics(payload_mass=mass, payload_com=(c, 0.0, 0.0)), ArmPhysics()):
        sim = make_plant(replace(base, physics=physics))
        sim.data.qpos[:] = q
        mujoco.mj_forward(sim.mjmodel, sim.data)
        inertia = np.zeros((2, 2))
        mujoco.mj_fullM(sim.mjmodel, sim.data, inertia)
        inertias.append(inertia)
    p = ArmParameters()
    reach = p.l2 + c  # [m] the payload's distance from joint 2
    s1, c1, s12, c12 = math.sin(q[0]), math.cos(q[0]), math.sin(q.sum()), math.cos(q.sum())
    jac = np.array([[-p.l1 * s1 - reach * s12, -reach * s12],
                    [p.l1 * c1 + reach * c12, reach * c12]])
    expected = mass * jac.T @ jac + 0.4 * mass * 0.02 ** 2 * np.ones((2, 2))
    np.testing.assert_allclose(inertias[0] - inertias[1], expected, rtol=0, atol=1e-12)


def test_an_arm_data_file_that_cannot_be_read_is_one_line(tmp_path):
    with pytest.raises(ConfigError) as err:
        load_arm_data(str(tmp_path))  # a folder, named as a parameter gives it
    assert str(err.value) == f'arm_data: cannot read {str(tmp_path)!r} (Is a directory)'


@pytest.mark.parametrize('text, message', [
    ('armature: [0.1]\n', 'arm_data: {file!r} is no arm data file (it needs joints and '
                          'armature, as config/arm_data/*.yaml)'),
    ('joints: [a, b]\narmature: [0.1]\n', 'arm_data armature: expected 2 values, got 1'),
    ('joints: [a, b]\narmature: [0.1, 0.2]\nfriction: 3\n',
     'arm_data: {file!r}: friction must be a mapping or null'),
    ('joints: [a, b]\narmature: [0.1, 0.2]\nfriction: {viscous: [1, 2], coulomb: [1]}\n',
     'arm_data friction.coulomb: expected 2 values, got 1'),
])
def test_a_bad_arm_data_file_is_one_line_naming_the_entry(tmp_path, text, message):
    file = tmp_path / 'arm.yaml'
    file.write_text(text)
    with pytest.raises(ConfigError) as err:
        load_arm_data(str(file))
    assert str(err.value) == message.format(file=str(file))


def test_dry_friction_without_a_static_value_is_coulomb():
    """Without F_st (0): no Stribeck peak, F_s sgn(dq) at every speed (a slow one too)."""
    tau = dry_friction([0.001, -2.0], [0.3, 0.2], [0.0, 0.0], 0.01)
    np.testing.assert_array_equal(tau, [0.3, -0.2])


@pytest.mark.parametrize('stage, changes, message', [
    (Sensor, {'counts_per_revolution': -1}, 'sensor.counts_per_revolution: must be >= 0, got -1'),
    (Sensor, {'position_noise': -1.0}, 'sensor.position_noise: must be >= 0, got -1.0'),
    (Sensor, {'velocity': 'guess'},
     "sensor.velocity: must be one of ['finite_difference', 'true'], got 'guess'"),
    (Sensor, {'velocity_cutoff': -1.0}, 'sensor.velocity_cutoff: must be >= 0, got -1.0'),
    (Sensor, {'seed': -1}, 'sensor.seed: must be >= 0, got -1'),
    (Actuator, {'latency': -1}, 'actuator.latency: must be >= 0, <= 1000, got -1'),
    # The parameter's maximum, which the Actuator did not have.
    (Actuator, {'latency': 2000}, 'actuator.latency: must be >= 0, <= 1000, got 2000'),
    (Actuator, {'bandwidth': -1.0}, 'actuator.bandwidth: must be >= 0, got -1.0'),
    (Actuator, {'rate_limit': -1.0}, 'actuator.rate_limit: must be >= 0, got -1.0'),
])
def test_sensor_and_actuator_errors_name_the_parameter(stage, changes, message):
    with pytest.raises(ConfigError) as err:
        stage(**changes)
    assert str(err.value) == message


def test_position_noise_is_the_seeds_gaussian_added():
    """The reading is q + N(0, std) drawn from ``seed``: the same draw as numpy's."""
    q, v = np.array([0.1, -0.2]), np.array([1.0, 2.0])
    stage = SensorStage(Sensor(position_noise=0.01, seed=7))
    qm, vm = stage.measure(q, v, None)
    np.testing.assert_array_equal(qm, q + np.random.default_rng(7).normal(0.0, 0.01, 2))
    # Velocity 'true': the plant's, whatever the noise did to the positions.
    np.testing.assert_array_equal(vm, v)
    np.testing.assert_array_equal(stage.measure(q, 2.0 * v, 0.01)[1], 2.0 * v)


def test_finite_difference_velocity_starts_at_the_true_one_with_or_without_dt():
    """The first sample has no earlier position: its velocity is the true one."""
    v = np.array([1.0, 2.0])
    for dt in (None, 0.01):
        stage = SensorStage(Sensor(velocity='finite_difference'))
        np.testing.assert_array_equal(stage.measure(np.zeros(2), v, dt)[1], v)


def test_an_arm_data_file_that_is_not_yaml_is_one_line(tmp_path):
    file = tmp_path / 'arm.yaml'
    file.write_text(': : :\n')
    with pytest.raises(ConfigError) as err:
        load_arm_data(str(file))
    # The parser's words, in one line.
    assert str(err.value).startswith(f'arm_data: {str(file)!r} is not YAML (while parsing a '
                                     'block mapping expected <block end>, but found')
    assert str(err.value).endswith(' line 1, column 1: : : : ^)')


def test_lag_factor_of_a_slow_filter():
    """Any cutoff > 0 filters (0.5 Hz too); 0 is no filter."""
    assert lag_factor(0.5, 0.01) == -math.expm1(-2.0 * math.pi * 0.5 * 0.01)
    assert lag_factor(0.0, 0.01) == 1.0
