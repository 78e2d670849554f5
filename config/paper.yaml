# The paper's scenario (section 4), in ROS 2 params format: pass it to each node with
#   --ros-args --params-file config/paper.yaml
# and to the offline simulation with `twolink sim config/paper.yaml`.
# Values the paper states are marked (paper); every other value is our choice, with
# the reason next to it. docs/PAPER.md reports how the results depend on them.
# Node sections are `/**/<node>` so they apply in any namespace (-r __ns:=/arm, or
# launch's PushRosNamespace); a later `<node>:` section or file overrides them.
/**:
  ros__parameters:
    joints: [joint1, joint2]
    mode: lockstep            # deterministic sim time; the graph equals `twolink sim`
    rate: 1000.0              # 1 kHz control rate: what torque-controlled arms run at
    use_sim_time: true        # lockstep: every node follows the plant's /clock

/**/plant:
  ros__parameters:
    clock_rate: 100.0         # lockstep: /clock every 10 steps; the sources publish windows
                              # ahead, so nothing waits on it (BENCHMARKS.md, lockstep graph)
    substeps: 10              # RK4 at 10 kHz inside each held period: ~1e-6 rad from a fine-step
                              # solution (Coulomb friction reversals limit the order)
    duration: 20.0            # the paper's plots span 20 s
    initial_position: [0.0, 0.0]   # q(0) = q_d(0) = 0; the transient comes from dq_d(0) = 0.5
    initial_velocity: [0.0, 0.0]   # at rest
    tip_force: [0.0, 0.2]     # h_e: light constant contact, 0.2 N across the link (paper: unstated)
    friction:
      viscous: [0.02, 0.02]   # F_v [N m s/rad], small geared-joint value (paper: unstated)
      coulomb: [0.01, 0.01]   # F_s [N m], about 1 % of the peak gravity torque (paper: unstated)
    arm:                      # Table 1 (paper); x axis along gravity, q = 0 hangs down
      m1: 0.1
      m2: 0.1
      l1: 0.8
      l2: 0.4
      p1: 0.4
      p2: 0.2
      I1: 0.064
      I2: 0.016
      g: 9.81

/**/trajectory:
  ros__parameters:
    points_per_message: 100   # a window of 100 periods per message, published ahead
    type: sine
    sine:
      amplitude: [0.5, 0.5]   # q_d = 0.5 sin t (paper)
      frequency: [1.0, 1.0]
      phase: [0.0, 0.0]
      offset: [0.0, 0.0]

/**/disturbance:
  ros__parameters:
    points_per_message: 100   # as the trajectory
    torque:
      pulse:
        start: 6.0            # at 6 s (paper)
        width: 0.1            # the paper's "0.5 delta(t)" has no width; 100 control periods
        amplitude: [0.5, 0.5] # 0.5 N m on both joints (paper: 0.5)

/**/controller:
  ros__parameters:
    type: absmc
    absmc:
      lam: [5.0, 5.0]         # lambda = diag(5, 5) (paper)
      k1: [50.0, 50.0]        # k1 = diag(50, 50) (paper)
      h: [3.0, 3.0]           # h = diag(3, 3) (paper)
      k2: 10.0                # paper: unstated. With a 1 kHz hold k2 below ~1.49 (no
                              # friction; ~1.0 with ours) is unstable: 10 leaves a wide
                              # margin (docs/PAPER.md, k2 stability boundary)
      phi_hat_limit: 2.0      # projection bound [N m], 4x the largest disturbance here
    model:
      mass_scale: 1.0         # the controller knows the plant's Table 1 model
