# ABSMC on a 7-joint torque-controlled arm, the Franka Emika Panda, modelled from its URDF
# (ROS 2 params format); config/real_arm.yaml's counterpart for an arm of n joints:
#   ros2 run twolink_ros controller --ros-args --params-file config/panda_real_arm.yaml \
#     -r joint_states:=/joint_states -r /controller/commands:=/effort_controller/commands
# franka_ros2 runs an effort controller of ros2_control on the FR3/Panda torque interface,
# which compensates gravity itself. docs/REAL_ARM.md explains the topics, watchdogs and
# limits. test/test_real_arm_panda.py runs this file unchanged (but for the command
# format) against the stand-in driver simulating urdf/panda.urdf (test/driver_standin.py).
/**:
  ros__parameters:
    joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5,
             panda_joint6, panda_joint7]  # the URDF's joint names, as the driver publishes
                              # them; also the order of a Float64MultiArray command
    mode: realtime            # wall clock: compute on every joint_states message
    use_sim_time: false
    rate: 200.0               # the trajectory node's rate [Hz]; the controller runs at the
                              # driver's joint_states rate (1 kHz on a real Panda)

/**/controller:
  ros__parameters:
    type: absmc
    command_format: float64_multi_array  # effort_controllers/JointGroupEffortController
    gravity_compensation: false  # the Panda's torque interface adds g(q) itself
    torque_limit: [20.0, 20.0, 20.0, 20.0, 5.0, 5.0, 5.0]  # [N m], about a quarter of the
                              # rated 87 / 12 N m; the tracking here needs under 1 N m
    model:
      urdf: package://twolink_ros/urdf/panda.urdf  # or the path of your arm's URDF
      tip_frame: ''           # the last link, panda_hand_tcp (the hand's tool centre point)
      gravity: [0.0, 0.0, -9.81]  # base frame of the URDF, z up
    absmc:
      lam: [5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0]   # the paper's gains, per joint: the law
      k1: [50.0, 50.0, 50.0, 50.0, 50.0, 50.0, 50.0]  # feeds back through B(q), so they
      h: [3.0, 3.0, 3.0, 3.0, 3.0, 3.0, 3.0]     # are accelerations, arm-independent
      k2: 100.0               # the paper's 10 is unstable here: phi_hat moves at B^-1 s / k2
                              # and the Panda's wrist B^-1 is about 100x the paper arm's.
                              # Measured on the stand-in loop (200 Hz hold, one period of
                              # latency): k2 = 10-20 oscillates (0.2-0.4 rad), 30 is
                              # marginal (5e-3 rad), >= 40 tracks to 1e-4 rad; 100 keeps a
                              # margin of 3. At 1 kHz the boundary is between 3 and 10.
      phi_hat_limit: 2.0      # [N m] projection of phi_hat: a few times the unmodelled
                              # torques (joint friction, a light payload)
    safety:
      state_timeout: 0.05     # as config/real_arm.yaml: 50 periods of a 1 kHz driver
      reference_timeout: 0.2
      safe_mode: damping
      safe_damping: 2.0       # [N m s/rad]
      max_reference_jump: 0.2
      max_future_stamp: 0.1
      max_stamp_age: 0.1
      reacquire_samples: 5
      max_torque_step: 0.5    # [N m] per command while control resumes

/**/trajectory:
  ros__parameters:
    type: sine                # 0.2 rad sines about the Panda's ready pose, inside every
    sine:                     # joint's limits (joint 4: -3.07 .. -0.07 rad)
      amplitude: [0.2, 0.2, 0.2, 0.2, 0.2, 0.2, 0.2]
      frequency: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
      phase: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      offset: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
