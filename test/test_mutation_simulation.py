"""
core/simulation.py where a mutation run found no test pinning it.

docs/MUTATION.md lists the mutants each test kills.
"""

from dataclasses import replace

import numpy as np
import pytest
from support import ROOT
from twolink_ros.core.plant import make_plant
from twolink_ros.core.real_arm import Actuator, ArmPhysics
from twolink_ros.core.simulation import closed_loop, simulate
from twolink_ros.formats.params_file import load_scenario

PAPER = ROOT / 'config' / 'paper.yaml'


@pytest.mark.parametrize('actuator', [Actuator(bandwidth=20.0), Actuator(rate_limit=30.0)],
                         ids=['lag', 'rate_limit'])
def test_phi_takes_the_torque_applied_over_each_period_behind_a_lag_or_rate_limit(actuator):
    """
    With armature phi holds a share of the torque the arm applies over period k.

    Behind a lag or a rate limit that torque depends on the period (20 Hz: 12 % of the
    step per 1 ms; 30 N m/s: 30 mN m per 1 ms); it is the torque the actuator stage
    holds after the plant's step k, read from a second run of the same loop.
    """
    pytest.importorskip('mujoco')
    scenario = load_scenario(PAPER)
    physics = ArmPhysics(armature=(0.05, 0.02))
    scenario = replace(scenario, duration=0.3, plant=replace(
        scenario.plant, substeps=2, engine='mujoco', physics=physics, actuator=actuator))
    result = simulate(scenario)
    plant = make_plant(scenario.plant)
    q, v, applied = [], [], []
    for step in closed_loop(scenario, scenario.controller, plant):
        q.append(plant.true_q)
        v.append(plant.true_v)
        if step.k:
            applied.append(plant.applied_torque)  # held over period k - 1
    held = plant._lumped_disturbance_series(np.array(q[:-1]), np.array(v[:-1]),
                                            result.tau_d[:-1], result.tip_force[:-1],
                                            np.array(applied))
    command = plant._lumped_disturbance_series(np.array(q[:-1]), np.array(v[:-1]),
                                               result.tau_d[:-1], result.tip_force[:-1],
                                               result.tau[:-1])
    assert np.abs(held - command).max() > 0.1  # [N m] (about 1): the stage matters here
    np.testing.assert_allclose(result.phi[:-1], held, rtol=0, atol=1e-12)
