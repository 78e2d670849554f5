<?xml version="1.0"?>
<!--
  The paper's planar two-link arm, Table 1: m1 = m2 = 0.1 kg, l1 = 0.8 m, l2 = 0.4 m,
  p1 = 0.4 m, p2 = 0.2 m (joint to centre of mass), I1 = 0.064, I2 = 0.016 kg m^2.

  Frame (docs/PAPER.md, twolink_ros/core/model.py): the base_link x axis points along
  gravity, so q = 0 hangs straight down along +x; the arm moves in the x-y plane and both
  joints rotate about z. Tip position = (l1 c1 + l2 c12, l1 s1 + l2 s12).
  With Pinocchio set model.gravity.linear = (9.81, 0, 0). To show the arm in RViz with
  world z up, attach base_link to a world link by a fixed joint with rpy="0 1.5708 0",
  which turns base x into world -z.

  The inertias are about each link's centre of mass (URDF convention); the paper's I1, I2
  enter the model B(q) as centroidal inertias (B11 = I1 + I2 + m1 p1^2 + m2 p2^2 + m2 l1^2
  + 2 m2 l1 p2 c2), so izz = I1, I2 here. Only izz acts in planar motion; ixx and iyy are
  chosen as for a slender link along x (ixx small, iyy = izz) so the tensor is physical.
  test/test_pinocchio.py checks this file against TwoLinkModel.
-->
<robot name="twolink">
  <link name="base_link"/>

  <!--
    Effort limits: 10 N m (joint1) and 5 N m (joint2) sit well above the peak torques of
    the paper scenario (config/paper.yaml): about 6.7 N m on joint1 at t = 0 (the
    dq_d(0) = 0.5 rad/s start transient) and 1.6 N m on joint2; the largest gravity
    torque is only (m1 p1 + m2 l1) g = 1.18 N m on joint1 and m2 p2 g = 0.2 N m on
    joint2. Velocity limits: 10 rad/s, far above the 0.5 rad/s reference and the
    1.3 rad/s peak of the scenario's transients.
  -->
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159265" upper="3.14159265" effort="10.0" velocity="10.0"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0.4 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="0.064" iyz="0" izz="0.064"/>
    </inertial>
    <visual>
      <origin xyz="0.4 0 0" rpy="0 1.5707963 0"/>
      <geometry>
        <cylinder radius="0.02" length="0.8"/>
      </geometry>
    </visual>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.8 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159265" upper="3.14159265" effort="5.0" velocity="10.0"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0.2 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="0.016" iyz="0" izz="0.016"/>
    </inertial>
    <visual>
      <origin xyz="0.2 0 0" rpy="0 1.5707963 0"/>
      <geometry>
        <cylinder radius="0.015" length="0.4"/>
      </geometry>
    </visual>
  </link>

  <joint name="tip_joint" type="fixed">
    <parent link="link2"/>
    <child link="tip"/>
    <origin xyz="0.4 0 0" rpy="0 0 0"/>
  </joint>

  <link name="tip"/>
</robot>
