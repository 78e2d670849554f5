"""
core/plant.py where a mutation run found no test pinning it.

docs/MUTATION.md lists the mutants each test kills.
"""

from dataclasses import replace
import sys

import numpy as np
import pytest
from support import ROOT
from twolink_ros.analysis.paper import scenario_notes
from twolink_ros.analysis.unknown_plant import unknown_to_controller
from twolink_ros.core.errors import ConfigError
from twolink_ros.core.model import Friction, UrdfArm
from twolink_ros.core.plant import make_plant, PlantConfig, UrdfPlant
from twolink_ros.core.real_arm import ArmPhysics
from twolink_ros.formats.params_file import load_scenario

PAPER = load_scenario(ROOT / 'config' / 'paper.yaml')


def test_the_report_names_the_engine_that_integrates():
    """The report's note of the plant names RK4, or MuJoCo's RK4 (``ENGINE_NAMES``)."""
    pytest.importorskip('mujoco')
    mujoco = replace(PAPER, plant=replace(PAPER.plant, engine='mujoco', substeps=2))
    assert scenario_notes(PAPER)[2].endswith(
        'control rate 1000 Hz with zero-order hold, 10 RK4 substeps per period (ours).')
    assert scenario_notes(mujoco)[2].endswith(
        'control rate 1000 Hz with zero-order hold, 2 MuJoCo RK4 substeps per period (ours).')


def test_one_value_of_armature_or_static_friction_is_one_per_joint():
    """The plant's physics holds a value per joint; the report names each joint's."""
    pytest.importorskip('mujoco')
    plant = replace(PAPER.plant, engine='mujoco', friction=Friction((0.0, 0.0), (0.1, 0.1)),
                    physics=ArmPhysics(armature=0.05, static_friction=0.2))
    assert plant.physics.armature == (0.05, 0.05)
    assert plant.physics.static_friction == (0.2, 0.2)
    assert unknown_to_controller(replace(PAPER, plant=plant)) == [
        'engine mujoco', 'armature 0.05, 0.05 kg m^2',
        'Stribeck friction 0.2, 0.2 N m at 0.01 rad/s']


def test_a_tip_force_of_four_axes_on_a_urdf_arm_is_one_line():
    arm = UrdfArm(str(ROOT / 'urdf' / 'twolink.urdf'), ('joint1', 'joint2'))
    with pytest.raises(ConfigError) as err:
        PlantConfig(urdf_arm=arm, tip_force=(1.0, 2.0, 3.0, 4.0))
    assert str(err.value) == ('tip_force: expected (x, y, z) or (x, y) [N] in the base frame, '
                              'got (1.0, 2.0, 3.0, 4.0)')


def test_the_mujoco_engine_without_mujoco_is_one_line(monkeypatch):
    """A Python where mujoco cannot import: the line says what to install."""
    monkeypatch.setitem(sys.modules, 'mujoco', None)
    with pytest.raises(ConfigError) as err:
        replace(PAPER.plant, engine='mujoco')
    assert str(err.value) == ("engine: mujoco needs the Python package 'mujoco' (pip install "
                              'mujoco; requirements.txt has it)')


def test_state_lists_are_the_state_as_lists_of_floats():
    """What the plant node publishes: (q, dq) of the paper arm and of an arm of a URDF."""
    start = {'initial_position': (0.3, -0.2), 'initial_velocity': (0.5, 1.5)}
    paper = make_plant(replace(PAPER.plant, **start))
    urdf = UrdfPlant(UrdfArm(str(ROOT / 'urdf' / 'twolink.urdf'), ('joint1', 'joint2')).load(),
                     **start)
    for plant in (paper, urdf):
        assert plant.state_lists() == ([0.3, -0.2], [0.5, 1.5])
        plant.step(0.0, 1e-3, (1.0, -1.0))
        q, v = plant.state_lists()
        assert (q, v) == (plant.q.tolist(), plant.v.tolist()) and q != [0.3, -0.2]
        assert all(type(x) is float for x in q + v)


def test_a_planar_tip_force_on_an_arm_of_a_urdf_has_no_z():
    """(x, y) is (x, y, 0) in the base frame: the Panda feels a z force, so it tells."""
    panda = UrdfArm(str(ROOT / 'urdf' / 'panda.urdf'), None).load()
    q, v, tau_d = np.full(panda.n, 0.3), np.zeros(panda.n), np.zeros(panda.n)
    planar, spatial = UrdfPlant(panda, tip_force=(1.0, 2.0)), UrdfPlant(panda)
    z = UrdfPlant(panda).lumped_disturbance(q, v, tau_d, (0.0, 0.0, 1.0))
    assert np.abs(z).max() > 0.1  # [N m] per N
    np.testing.assert_array_equal(planar.lumped_disturbance(q, v, tau_d, (0.5, 0.5)),
                                  spatial.lumped_disturbance(q, v, tau_d, (1.5, 2.5, 0.0)))


@pytest.mark.parametrize('given, text', [
    ({'friction': Friction((0.1,), (0.1,))}, 'friction.viscous: expected 2 values, got 1'),
    ({'tip_force': (1.0, 2.0, 3.0, 4.0)}, 'tip_force: expected 3 values, got 4'),
    ({'initial_position': (1.0,)}, 'initial_position: expected 2 values, got 1'),
    ({'initial_velocity': (1.0,)}, 'initial_velocity: expected 2 values, got 1'),
    ({'substeps': 0}, 'substeps: must be >= 1, <= 1000, got 0'),
    ({'substeps': 2.5}, 'substeps: expected an integer, got 2.5')])
def test_a_bad_argument_of_a_urdf_plant_is_one_line_naming_it(given, text):
    twolink = UrdfArm(str(ROOT / 'urdf' / 'twolink.urdf'), ('joint1', 'joint2')).load()
    with pytest.raises(ConfigError) as err:
        UrdfPlant(twolink, **given)
    assert str(err.value) == text
