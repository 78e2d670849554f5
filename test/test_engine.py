"""
The MuJoCo plant engine (core/engine.py) against the RK4 plant, on the shipped arms.

MuJoCo's URDF import keeps the inertias as given (twolink.urdf is Table 1; B(q) and g(q)
of the UR5 and the Panda equal Pinocchio's), and on the ideal arms the two plants agree
within the tolerance derived in docs/ENGINES.md: both are the classic RK4 at the same
step on the same held input, so only round-off separates them.
"""

from dataclasses import replace

import numpy as np
import pytest
from support import ROOT
from twolink_ros.core.builders import plant_from_params, validate_node
from twolink_ros.core.errors import ConfigError
from twolink_ros.core.model import ArmParameters, Friction, TwoLinkModel
from twolink_ros.core.params import PLANT, with_defaults
from twolink_ros.core.plant import make_plant
from twolink_ros.core.simulation import simulate
from twolink_ros.formats.params_file import load_scenario

mujoco = pytest.importorskip('mujoco')

TWOLINK = ROOT / 'urdf' / 'twolink.urdf'
CONFIGS = {'paper': 'paper.yaml', 'ur5': 'ur5.yaml', 'panda': 'panda.yaml'}


def _scenario(arm: str, engine: str, duration: float = 1.0, ideal: bool = True):
    scenario = load_scenario(ROOT / 'config' / CONFIGS[arm])
    plant = scenario.plant
    if ideal:  # no friction, no contact: the rigid bodies alone
        n = len(plant.initial_position)
        plant = replace(plant, friction=Friction((0.0,) * n, (0.0,) * n),
                        tip_force=(0.0,) * len(plant.tip_force))
    return replace(scenario, duration=duration, plant=replace(plant, engine=engine))


def planar_arm_of(model) -> dict:
    """
    Return the paper arm's parameters as MuJoCo reads them from urdf/twolink.urdf.

    m1, m2 [kg], p1, p2 (joint to centre of mass), l1, l2 [m], I1, I2 (centroidal, about
    the joint axis z) [kg m^2]: what ``ArmParameters`` holds (Table 1).
    """
    import mujoco  # only the MuJoCo tests import it

    def izz(body):
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, model.body_iquat[body])
        rot = rot.reshape(3, 3)
        return float((rot @ np.diag(model.body_inertia[body]) @ rot.T)[2, 2])

    link1, link2, tip = (model.body(name).id for name in ('link1', 'link2', 'tip'))
    return {'m1': float(model.body_mass[link1]), 'm2': float(model.body_mass[link2]),
            'l1': float(model.body_pos[link2][0]), 'l2': float(model.body_pos[tip][0]),
            'p1': float(model.body_ipos[link1][0]), 'p2': float(model.body_ipos[link2][0]),
            'I1': izz(link1), 'I2': izz(link2)}


def test_mujoco_reads_twolink_urdf_as_table_1():
    """Masses, lengths, centres of mass, centroidal inertias: ArmParameters' defaults."""
    from twolink_ros.core.engine import load_mujoco, PAPER_URDF
    from twolink_ros.core.urdf_model import resolve_urdf
    model, _, _ = load_mujoco(resolve_urdf(PAPER_URDF), ('joint1', 'joint2'), 'tip',
                              (9.81, 0.0, 0.0), (0.0, (0.0, 0.0, 0.0)))
    table_1 = ArmParameters()
    read = planar_arm_of(model)
    assert read == pytest.approx({k: getattr(table_1, k) for k in read}, rel=1e-12)


@pytest.mark.parametrize('arm', sorted(CONFIGS))
def test_mujoco_model_equals_the_rk4_plants_model(arm):
    """B(q) and the bias C dq + g of MuJoCo equal the RK4 plant's model (base x along g)."""
    plant = make_plant(_scenario(arm, 'mujoco').plant)
    model, m, d = plant.model, plant.mjmodel, plant.data
    rng = np.random.default_rng(3)
    n = m.nv
    for _ in range(5):
        q, v = rng.uniform(-1.5, 1.5, n), rng.uniform(-1.0, 1.0, n)
        d.qpos[:], d.qvel[:] = q, v
        mujoco.mj_forward(m, d)
        full = np.zeros((n, n))
        mujoco.mj_fullM(m, d, full)
        np.testing.assert_allclose(full, model.inertia(q), rtol=0, atol=1e-12)
        bias = model.coriolis_torque(q, v) + model.gravity(q)
        np.testing.assert_allclose(d.qfrc_bias, bias, rtol=0, atol=1e-11)


def test_paper_arm_hangs_down_along_base_x():
    """Gravity of the paper arm's frame: q = 0 is at rest, q = (pi/2, 0) holds the arm out."""
    plant = make_plant(_scenario('paper', 'mujoco').plant)
    m, d = plant.mjmodel, plant.data
    p = ArmParameters()
    d.qpos[:], d.qvel[:] = 0.0, 0.0
    mujoco.mj_forward(m, d)
    assert d.qfrc_bias == pytest.approx([0.0, 0.0], abs=1e-15)
    d.qpos[:] = (np.pi / 2, 0.0)
    mujoco.mj_forward(m, d)
    assert d.qfrc_bias == pytest.approx(TwoLinkModel(p).gravity(np.array([np.pi / 2, 0.0])),
                                        abs=1e-12)
    assert d.qfrc_bias[0] == pytest.approx((p.m1 * p.p1 + p.m2 * (p.l1 + p.p2)) * p.g,
                                           rel=1e-12)


def _roundoff_bound(result, model) -> float:
    """
    Return the tolerance of docs/ENGINES.md: T^2 kappa eps max|ddq| [rad].

    Two evaluations of the same ddq differ by at most kappa(B) eps |ddq| (eps the double's
    unit round-off, kappa the condition number of B); summed over the run this is at most
    T kappa eps max|ddq| in velocity and T^2 kappa eps max|ddq| in position, the feedback
    (which damps it) neglected. The truncation errors of the two RK4s at the same step
    are the same function of h and cancel.
    """
    t = result.t
    ddq = np.abs(np.gradient(result.v, t, axis=0)).max()
    kappa = max(np.linalg.cond(model.inertia(q)) for q in result.q[::100])
    return t[-1] ** 2 * kappa * np.finfo(float).eps * ddq


@pytest.mark.parametrize('arm', sorted(CONFIGS))
def test_mujoco_plant_agrees_with_rk4_on_the_ideal_arm(arm):
    rk4, mj = (simulate(_scenario(arm, engine)) for engine in ('rk4', 'mujoco'))
    bound = _roundoff_bound(rk4, make_plant(_scenario(arm, 'rk4').plant).model)
    assert 0 < bound < 1e-9
    assert np.abs(rk4.q - mj.q).max() <= bound
    assert np.abs(rk4.v - mj.v).max() <= bound / rk4.t[-1]
    np.testing.assert_allclose(mj.tau, rk4.tau, rtol=0, atol=1e-6)


@pytest.mark.parametrize('arm', ['paper', 'panda'])
def test_viscous_friction_and_tip_force_are_the_same_physics(arm):
    """F_v dq (MuJoCo's damping) and J^T h_e (a force at the tip body) agree as tightly."""
    scenario = _scenario(arm, 'rk4')
    n = len(scenario.plant.initial_position)
    plant = replace(scenario.plant, friction=Friction((0.05,) * n, (0.0,) * n),
                    tip_force=(0.0, 0.3) if arm == 'paper' else (0.0, 2.0, -3.0))
    rk4, mj = (simulate(replace(scenario, plant=replace(plant, engine=e)))
               for e in ('rk4', 'mujoco'))
    assert np.abs(rk4.phi).max() > 0.01
    bound = _roundoff_bound(rk4, make_plant(plant).model)
    assert np.abs(rk4.q - mj.q).max() <= bound
    np.testing.assert_allclose(mj.phi, rk4.phi, rtol=0, atol=1e-9)
    # The wrong sign of the contact force (the arm pulled by +h_e) is far outside it.
    flipped = simulate(replace(scenario, plant=replace(plant, engine='mujoco', tip_force=tuple(
        -np.asarray(plant.tip_force)))))
    assert np.abs(flipped.q - rk4.q).max() > 1e3 * bound


def test_coulomb_friction_held_per_mujoco_step():
    """F_s sgn(dq) held over a MuJoCo step: close to the RK4 plant, not to round-off."""
    rk4, mj = (simulate(_scenario('paper', e, ideal=False)) for e in ('rk4', 'mujoco'))
    fine = simulate(replace(_scenario('paper', 'rk4', ideal=False), plant=replace(
        _scenario('paper', 'rk4', ideal=False).plant, substeps=40)))
    gap = np.abs(rk4.q - mj.q).max()
    # Of the order of the RK4 plant's own error at its step (from a 4x finer one).
    assert 1e-9 < gap < 10 * np.abs(rk4.q - fine.q).max()


def test_engine_is_a_checked_parameter():
    with pytest.raises(ConfigError, match=r"plant.engine: must be one of \['mujoco', 'rk4'\]"):
        plant_from_params(with_defaults(PLANT, {'engine': 'ode'}, 'plant'))
    # Refused by the validation (before any node starts), not when the plant is built.
    with pytest.raises(ConfigError, match=r'plant.engine: mujoco simulates the paper arm of '
                       r'urdf/twolink.urdf \(Table 1, m2 = 0.1\); arm.m2 = 0.2 differs'):
        validate_node('plant', {'engine': 'mujoco', 'arm.m2': 0.2})
    assert plant_from_params(with_defaults(PLANT, {'engine': 'mujoco', 'arm.m2': 0.2,
                                                   'arm.urdf': str(TWOLINK)}, 'plant'))


def test_paper_scenario_default_engine_is_rk4():
    assert load_scenario(ROOT / 'config' / 'paper.yaml').plant.engine == 'rk4'
    assert type(make_plant(load_scenario(ROOT / 'config' / 'paper.yaml').plant)).__name__ == (
        'PlantSimulator')


def test_a_diverging_mujoco_lane_ends_in_nan_as_the_rk4_one(capfd, tmp_path, monkeypatch):
    """
    A diverging state: NaN, where MuJoCo's own reset to the initial state would hide it.

    Its warning is one line on stderr, and no MUJOCO_LOG.TXT is left in the working folder.
    """
    monkeypatch.chdir(tmp_path)
    from twolink_ros.core.batch import Lanes, simulate_batch
    scenario = _scenario('paper', 'rk4', ideal=False)
    scenario = replace(scenario, controller=replace(scenario.controller,
                                                    torque_limit=(1e12, 1e12)))
    lanes = Lanes.like(scenario, 2, mass_scale=[1.0, 100.0])
    rk4, mj = (simulate_batch(replace(scenario, plant=replace(scenario.plant, engine=e)),
                              lanes, substeps=2, settle=0.5) for e in ('rk4', 'mujoco'))
    np.testing.assert_array_equal(mj.finite, [True, False])
    np.testing.assert_array_equal(mj.tracking_ok(0.05), rk4.tracking_ok(0.05))
    assert np.isnan(mj.max_abs_error[1]).all() and np.isnan(rk4.max_abs_error[1]).all()
    out, err = capfd.readouterr()
    assert 'unstable' not in out and 'mujoco: Nan, Inf or huge value' in err
    assert not list(tmp_path.iterdir())
