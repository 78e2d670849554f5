"""
core/plant.py where a mutation run found no test pinning it.

docs/MUTATION.md lists the mutants each test kills.
"""

from dataclasses import replace

import pytest
from support import ROOT
from twolink_ros.analysis.paper import scenario_notes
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
