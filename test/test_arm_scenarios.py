"""
Arms of n joints from their URDF, offline: the paper's scenario on the UR5 and the Panda.

The same ``simulate`` that runs the paper arm runs ``UrdfPlant`` and a controller whose
model is a ``UrdfModel`` (Pinocchio). On urdf/twolink.urdf that path gives the paper
arm's closed-form results; config/ur5.yaml and config/panda.yaml converge and recover
from their torque pulse.
"""

from dataclasses import replace
import json
import subprocess

import numpy as np
import pytest
from support import BIN, ROOT
from twolink_ros.core.config import load_scenario
from twolink_ros.core.model import UrdfArm
from twolink_ros.core.simulation import simulate

PAPER = ROOT / 'config' / 'paper.yaml'
TWOLINK = str(ROOT / 'urdf' / 'twolink.urdf')
PAPER_GRAVITY = (9.81, 0.0, 0.0)  # urdf/twolink.urdf's base x points along gravity


@pytest.mark.parametrize('kind', ['absmc', 'computed_torque'])
def test_twolink_urdf_runs_the_paper_scenario(kind):
    """Plant and controller model from urdf/twolink.urdf equal the closed form to 1e-9."""
    paper = load_scenario(PAPER)
    paper = replace(paper, duration=6.5, plant=replace(paper.plant, substeps=2))  # the pulse
    arm = UrdfArm(TWOLINK, paper.joints, gravity=PAPER_GRAVITY)
    urdf = replace(paper, plant=replace(paper.plant, urdf_arm=arm),
                   controller=replace(paper.controller, urdf_arm=arm))
    closed, through_urdf = simulate(paper, kind), simulate(urdf, kind)
    assert through_urdf.arm == TWOLINK and closed.arm == 'paper'
    for name in closed.FIELDS:
        ours, theirs = getattr(through_urdf, name), getattr(closed, name)
        if name in ('tip', 'tip_d'):
            np.testing.assert_allclose(ours[:, 2], 0.0, atol=1e-12)  # the plane z = 0
            ours = ours[:, :2]
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-9, err_msg=name)
    assert np.abs(closed.tau_d).max() == 0.5  # the pulse was in the window


@pytest.mark.parametrize('config, joints', [('ur5.yaml', 6), ('panda.yaml', 7)])
def test_arm_converges_and_recovers_from_its_pulse(config, joints):
    scenario = replace(load_scenario(ROOT / 'config' / config), duration=10.0)
    result = simulate(scenario)
    assert result.q.shape == (10001, joints) and result.tip.shape == (10001, 3)
    assert np.isfinite(result.tau).all()
    limit = np.asarray(scenario.controller.torque_limit)
    assert np.all(np.abs(result.tau) <= limit)
    error = np.abs(result.e1)
    settled = (result.t >= 4.0) & (result.t < 6.0)   # before the pulse at 6 s
    recovered = result.t >= 9.0
    # Coulomb friction the model does not know keeps a few mrad on the wrists (the sine
    # reverses every half period): 4.4e-3 (UR5) and 7.8e-3 rad (Panda) measured.
    assert error[settled].max() < 0.01, error[settled].max(axis=0)
    assert error[recovered].max() < 0.01, error[recovered].max(axis=0)
    assert error[(result.t >= 6.0) & (result.t < 9.0)].max() > error[settled].max()  # it hit


def test_twolink_sim_reports_an_arm_of_seven_joints(tmp_path):
    """`twolink sim --out` writes every figure with a row per joint, and no paper numbers."""
    out = tmp_path / 'panda'
    proc = subprocess.run([str(BIN / 'twolink'), 'sim', str(ROOT / 'config' / 'panda.yaml'),
                           '--duration', '6.2', '--out', str(out)], capture_output=True,
                          text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr
    metrics = json.loads((out / 'metrics.json').read_text())
    evaluation = metrics['paper']  # the regimes, and the paper's numbers for its arm only
    assert evaluation['paper'] is None and evaluation['comparison'] == []
    assert len(metrics['joints']) == 7
    assert all(metrics[joint]['max_abs_error'] < 0.1 for joint in metrics['joints'])
    figures = sorted(p.name for p in out.glob('fig*.png'))
    assert len(figures) == 7, figures
    assert "paper's numbers" not in proc.stdout
    assert "paper's numbers" not in (out / 'report.md').read_text()


@pytest.mark.parametrize('command', ['run', 'sweep'])
def test_graph_and_sweep_refuse_an_arm_of_a_urdf_in_one_line(command):
    proc = subprocess.run([str(BIN / 'twolink'), command, str(ROOT / 'config' / 'panda.yaml')],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and 'plant.arm.urdf' in lines[0], proc.stderr
