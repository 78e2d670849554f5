"""
What the mutation run of core/engine.py found untested (docs/MUTATION.md, issue 25).

MuJoCo's URDF import as the engine prepares it: the joints a plant does not move are
locked, and each URDF it cannot use is one line naming the field.
"""

import re

import pytest
from support import ROOT
from twolink_ros.core.errors import ConfigError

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
