"""
What the mutation run of core/engine.py found untested (docs/MUTATION.md, issue 25).

MuJoCo's URDF import as the engine prepares it: the joints a plant does not move are
locked, and each URDF it cannot use is one line naming the field. The lumped
disturbance phi of a MuJoCo plant: the RK4 plant's on the nominal arm, and with a model
error the term that closes the nominal arm's equation of motion.
"""

from dataclasses import replace
import re

import numpy as np
import pytest
from support import ROOT
from twolink_ros.core.errors import ConfigError
from twolink_ros.core.model import Friction
from twolink_ros.core.plant import make_plant
from twolink_ros.core.real_arm import ArmPhysics
from twolink_ros.formats.params_file import load_scenario

mujoco = pytest.importorskip('mujoco')

from twolink_ros.core.engine import load_mujoco, urdf_for_mujoco  # noqa: E402, I100

PANDA = ROOT / 'urdf' / 'panda.urdf'
NO_PAYLOAD = (0.0, (0.0, 0.0, 0.0))


def test_joints_a_plant_does_not_move_are_locked():
    """Two of the Panda's seven: MuJoCo moves those two, the others are fixed at 0."""
    joints = ('panda_joint1', 'panda_joint2')
    model, qadr, tip = load_mujoco(PANDA, joints, 'panda_link2', (0.0, 0.0, -9.81),
                                   NO_PAYLOAD)
    assert model.njnt == model.nv == 2 and qadr.tolist() == [0, 1]
    assert mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, tip) == 'twolink_tip_point'
    text = urdf_for_mujoco(PANDA.read_text(), set(joints))
    kinds = dict(re.findall(r'<joint name="([^"]*)" type="([a-z]+)"', text))
    assert kinds['panda_joint1'] == kinds['panda_joint2'] == 'revolute'
    assert {kinds[f'panda_joint{i}'] for i in range(3, 8)} == {'fixed'}


def test_a_urdf_without_a_robot_element_is_one_line():
    with pytest.raises(ConfigError) as err:
        urdf_for_mujoco('<sdf><model name="arm"/></sdf>', set())
    assert str(err.value) == 'arm.urdf: no <robot> element'


def test_a_urdf_mujoco_cannot_load_is_one_line_with_its_reason(tmp_path):
    urdf = tmp_path / 'broken.urdf'
    urdf.write_text('<robot name="x"><link name="a"/><joint name="j" type="revolute">'
                    '<parent link="a"/><child link="b"/></joint></robot>')
    with pytest.raises(ValueError) as mujocos:
        mujoco.MjSpec.from_string(urdf_for_mujoco(urdf.read_text(), {'j'}))
    reason = ' '.join(str(mujocos.value).split())  # MuJoCo's lines, as one
    assert reason.startswith('XML Error: URDF joint parent or child missing Element')
    with pytest.raises(ConfigError) as err:
        load_mujoco(urdf, ('j',), 'a', (0.0, 0.0, -9.81), NO_PAYLOAD)
    assert str(err.value) == f"arm.urdf: MuJoCo cannot load '{urdf}': {reason}"


def test_a_tip_frame_that_is_no_link_is_one_line():
    with pytest.raises(ConfigError) as err:
        load_mujoco(PANDA, ('panda_joint1',), 'gripper', (0.0, 0.0, -9.81), NO_PAYLOAD)
    assert str(err.value) == (f"arm.tip_frame: 'gripper' is not a link of '{PANDA}' (the "
                              'MuJoCo engine applies the tip force at a link)')


def test_joints_in_another_order_than_the_chain_are_one_line():
    joints = ('panda_joint2', 'panda_joint1')
    with pytest.raises(ConfigError) as err:
        load_mujoco(PANDA, joints, 'panda_link2', (0.0, 0.0, -9.81), NO_PAYLOAD)
    assert str(err.value) == ("joints: MuJoCo has the movable joints ['panda_joint1', "
                              f"'panda_joint2'] of '{PANDA}', the plant ['panda_joint2', "
                              "'panda_joint1']")


def test_a_mujoco_warning_is_one_line_on_stderr(capfd):
    """
    A state MuJoCo finds diverging: its warning as 'mujoco: ...', then NaN for good.

    Its time is the plant's: the start of the fourth period, 3 ms.
    """
    plant = make_plant(replace(_plant(), friction=Friction((0.2, 0.1), (0.0, 0.0))))
    for k in range(6):
        plant.step(k * 1e-3, 1e-3, [1.0, 1.0] if k < 3 else [1e30, 1e30])
    assert np.isnan(plant.q).all() and np.isnan(plant.v).all()
    lines = capfd.readouterr().err.splitlines()
    assert lines[0].endswith(' Time = 0.0030.')
    warning = (r'mujoco: Nan, Inf or huge value in Q\S+ at DOF \d+\. The simulation is '
               r'unstable\. Time = \S+\.')
    assert all(re.fullmatch(warning, line) for line in lines), lines


# --- phi, the lumped disturbance the controller's model lacks ----------------------------

Q, V = np.array([0.4, -0.7]), np.array([0.8, -0.5])  # a pose moving in both joints
TAU_D, TIP = np.array([0.3, -0.2]), np.array([1.5, -2.0])  # [N m], [N] in x, y
TAU = np.array([2.0, -1.0])                               # [N m] the torque applied


def _plant(**physics):
    """Return the paper arm's plant config: friction, a tip force, MuJoCo, ``physics``."""
    scenario = load_scenario(ROOT / 'config' / 'paper.yaml')
    plant = replace(scenario.plant, engine='mujoco', substeps=2, tip_force=(0.5, 0.25),
                    friction=Friction((0.2, 0.1), (0.15, 0.05)),
                    physics=ArmPhysics(**physics))
    return plant


def test_phi_of_the_nominal_mujoco_arm_is_the_rk4_plants():
    """Viscous and Coulomb friction, J^T h_e of both tip forces and tau_d: eq. (43)'s phi."""
    config = _plant()
    mujoco_plant, rk4 = make_plant(config), make_plant(replace(config, engine='rk4'))
    expected = rk4.lumped_disturbance(Q, V, TAU_D, TIP)
    assert np.abs(expected - (np.array([0.2, 0.1]) * V + [0.15, -0.05] + TAU_D)).min() > 0.1
    np.testing.assert_allclose(mujoco_plant.lumped_disturbance(Q, V, TAU_D, TIP), expected,
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(mujoco_plant.lumped_disturbance(Q, V, TAU_D, TIP, TAU),
                               expected, rtol=0, atol=1e-12)  # nominal: tau not needed
    series = mujoco_plant._lumped_disturbance_series([Q, -Q], [V, V], [TAU_D, TAU_D],
                                                     [TIP, TIP], [TAU, TAU])
    np.testing.assert_allclose(series, [expected, rk4.lumped_disturbance(-Q, V, TAU_D, TIP)],
                               rtol=0, atol=1e-12)


def test_phi_with_a_model_error_closes_the_nominal_equation_of_motion():
    """
    With armature, Stribeck friction and a payload: B0 ddq + C0 dq + g0 + phi = tau.

    ddq is the MuJoCo arm's acceleration under tau, tau_d, friction and both tip forces,
    by a step of 1 us (its error O(1e-6) of ddq); B0, C0, g0 the nominal arm's.
    """
    plant = make_plant(_plant(armature=(0.05, 0.02), static_friction=(0.3, 0.1),
                              stribeck_velocity=1.0, payload_mass=0.2))
    plant.data.qpos[:], plant.data.qvel[:] = Q, V
    dt = 1e-6
    plant.step(0.0, dt, TAU, TAU_D, TIP)
    ddq = (plant.v - V) / dt
    phi = plant.lumped_disturbance(Q, V, TAU_D, TIP, TAU)
    nominal = plant.model.inverse_dynamics(Q, V, ddq)
    np.testing.assert_allclose(nominal + phi, TAU, rtol=0, atol=1e-4)
    series = plant._lumped_disturbance_series([Q], [V], [TAU_D], [TIP], [TAU])
    np.testing.assert_allclose(series, [phi], rtol=0, atol=1e-12)


def test_the_tip_force_and_tau_d_of_a_step_add_to_the_plants():
    """What acts is the sum of the plant's and the step's tip force, and tau - tau_d."""
    def run(config_tip, tip, tau, tau_d):
        scenario_plant = replace(_plant(), tip_force=config_tip, friction=Friction(
            (0.2, 0.1), (0.0, 0.0)))
        plant = make_plant(scenario_plant)
        for k in range(20):
            plant.step(k * 1e-3, 1e-3, tau, tau_d, tip)
        return plant.state_lists()

    both = run((0.5, 0.25), (1.0, -2.0), [2.0, -1.0], [0.5, 0.5])
    assert both == run((1.5, -1.75), None, [1.5, -1.5], None)
    assert both == run((0.0, 0.0), (1.5, -1.75), [1.5, -1.5], [0.0, 0.0])
    assert both != run((0.5, 0.25), None, [1.5, -1.5], None)
