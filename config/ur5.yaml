# The paper's scenario on a 6-joint arm, the Universal Robots UR5, from its URDF
# (urdf/ur5.urdf: published inertial parameters, see urdf/README.md):
#   twolink sim config/ur5.yaml          (offline, the same objects the nodes run)
# Gravity on, joint friction in the plant that the controller's model does not know, a
# torque pulse at 6 s; 0.2 rad sines about the ready pose, inside every joint's limits.
# The gains are the paper's per joint; k2 is chosen from its measured boundary (below).
/**:
  ros__parameters:
    joints: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint,
             wrist_2_joint, wrist_3_joint]
    mode: lockstep
    rate: 1000.0
    use_sim_time: true

/**/plant:
  ros__parameters:
    clock_rate: 100.0
    substeps: 2             # RK4 steps per 1 ms period (the paper's 10 add no accuracy
                            # that the tracking could show, at 5x the cost)
    duration: 20.0
    initial_position: [0.0, -1.571, 1.571, -1.571, -1.571, 0.0]  # elbow up, tool down
    initial_velocity: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    tip_force: [0.0, 0.0, 0.0]  # [N] constant contact force at tool0, base frame
    friction:               # [N m s/rad], [N m]: of the order identified for a UR5
      viscous: [0.1, 0.1, 0.1, 0.05, 0.05, 0.05]
      coulomb: [0.5, 0.5, 0.5, 0.2, 0.2, 0.2]
    arm:
      urdf: package://twolink_ros/urdf/ur5.urdf
      tip_frame: ''         # tool0
      gravity: [0.0, 0.0, -9.81]

/**/trajectory:
  ros__parameters:
    points_per_message: 100
    type: sine
    sine:
      amplitude: [0.2, 0.2, 0.2, 0.2, 0.2, 0.2]
      frequency: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
      phase: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      offset: [0.0, -1.571, 1.571, -1.571, -1.571, 0.0]

/**/disturbance:
  ros__parameters:
    points_per_message: 100
    torque:
      pulse:
        start: 6.0
        width: 0.1
        amplitude: [5.0, 5.0, 5.0, 1.0, 1.0, 1.0]  # [N m]

/**/controller:
  ros__parameters:
    type: absmc
    torque_limit: [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]  # the URDF's effort limits
    absmc:
      lam: [5.0, 5.0, 5.0, 5.0, 5.0, 5.0]
      k1: [50.0, 50.0, 50.0, 50.0, 50.0, 50.0]
      h: [3.0, 3.0, 3.0, 3.0, 3.0, 3.0]
      k2: 3.0               # 3x the boundary of this arm's adaptive loop at 1 kHz,
                            # k2 = 0.86-1.07 (bench/k2_boundary.py, no friction); a
                            # margin for half the rate or model error
      phi_hat_limit: 10.0   # [N m]: above friction plus the pulse
    model:
      urdf: package://twolink_ros/urdf/ur5.urdf
      tip_frame: ''
      gravity: [0.0, 0.0, -9.81]
