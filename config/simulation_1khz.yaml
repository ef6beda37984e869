# The Section 5.1 scenario as a 1 kHz sampled loop, which is what a ROS 2 control loop runs.
# Same arm, uncertainty, fault, path and initial state as config/simulation.yaml; the gains
# are DESIGNED for a 1 ms zero-order-hold loop under a torque limit (docs/model.md, "Gains for
# a 1 kHz loop"), not fitted to any table. The paper's own gains diverge at 1 ms.
/**:
  ros__parameters:
    arm:
      masses_kg: [1.0, 1.0]
      link_lengths_m: [0.2, 0.2]
      com_distances_m: [0.1, 0.1]
      inertias_kgm2: [0.64, 0.16]
      gravity_mps2: 9.8
      joint_names: [joint1, joint2]
    loop:
      rate_hz: 1000.0         # the control loop: bridge cycle, controller, contour-sim (sampled)

planner_node:
  ros__parameters:
    path:
      # Eq (47): (3,1) -> (1,3) -> (1,1) -> (3,1) in path units. The arm reaches 0.4 m, so
      # the units cannot be metres; 1 unit = 0.1 m makes the triangle reachable everywhere
      # (radius 0.14 .. 0.32 m) and keeps it clear of the singular boundary (docs/model.md).
      x: [3.0, 1.0, 1.0, 3.0]
      y: [1.0, 3.0, 1.0, 1.0]
      unit_m: 0.1
    planner:
      profile: raw            # contour-sim --path overrides: raw (Table 1) / parabolic (Table 2)
      elbow: 1                # q2 > 0: the branch closest to the initial state [0.3, 0.3]
      timing: duration
      segment_durations_s: [1.0, 1.0, 1.0]
      blend: time             # parabolic transitions of 0.1 s at every corner
      blend_time_s: 0.1
      max_acceleration_mps2: 5.0
      start: abrupt           # the paper's reference starts moving at t = 0
      end: abrupt
      table_period_s: 0.001

controller_node:
  ros__parameters:
    controller:
      type: ccc_antsmc
      model_coriolis: textbook     # the controller's Coriolis model: textbook | paper
      gain_scale_nm_per_unit: 1.0  # the simulation gains are in N m
    pid:                           # omega_n = 40 rad/s, zeta = 1 on the nominal M11, M22
      kp: [1440.0, 272.0]
      ki: [5760.0, 1088.0]
      kd: [72.0, 13.6]
      integral_limit_rad_s: [1.0, 1.0]
    surface:                       # eq (11): surface slope at e = 0 about 110 1/s
      c1: [5.0, 5.0]
      c2: [5.0, 5.0]
      eta: [0.5, 0.5]
      alpha: 3
      beta: 5
      singularity_threshold_rad: 0.01
    switching:
      upsilon: [180.0, 34.0]       # upsilon_i dt / M_ii = 0.2
      norm: elementwise            # |s| in eq (20)/(26): elementwise | euclidean
    ntsmc:
      uncertainty_bound_nm: 55.0   # a-priori ||phi|| + ||f|| for |dq| <= 2 rad/s (docs/model.md)
    antsmc:
      xi: 2000.0
      adaptive_law: lyapunov       # lyapunov (dK/dt = -xi s) | paper (eq 25 as printed)
      switching_gain: upsilon      # the undefined k-hat of eq (26): upsilon | estimate_norm
      estimate_limit_nm: [60.0, 20.0]
    ccc:                           # designed: contour-sim ccc-gains --config <this file> --path parabolic
      kp: 1.25e+6                  # eq (41) [N/m]: m_n omega^2, omega = 573 rad/s (half the 1 ms bound)
      kd: 3.05e+3                  # eq (41) [N s/m]: 2 zeta omega m_n, zeta = 0.7
      force_limit_n: 88.5          # the torque the planned motion leaves free, along the normal
      reference_gain: 1.34         # form reference (k, half its 1 ms bound)
      correction_limit_m: 4.59e-4  # form reference
      sign: negative_feedback      # negative_feedback | paper (eq 42 as printed)
      form: torque_unintegrated    # torque (eq 42) | torque_unintegrated | reference (docs/model.md 5.1)
    model_error:
      mass_scale: [1.0, 1.0]
      inertia_scale: [1.0, 1.0]

bridge_node:
  ros__parameters:
    plant:
      coriolis: textbook
      torque_saturation: true      # sized to cover the 49 N m fault on joint 1
      torque_limit_nm: [80.0, 20.0]
    uncertainty:
      scale: 1.0
    fault:
      onset_time_s: [1.5, 1.5]
      evolution_rate_per_s: [10.0, 10.0]   # not given in the paper (docs/model.md)
      magnitude_scale: [1.0, 0.0]          # phi_f acts on joint 1 only (Section 5.1)
    backend:                       # the simulated rig, which contour_sim simulates too
      type: sim
      mode: lockstep               # one plant step per command, /clock = sample time
      sim:
        substeps: 10               # RK4 sub-steps of 1e-4 s per 1 ms loop period
        initial_position_rad: [0.3, 0.3]   # the Section 5.1 start, off the path
        initial_velocity_rad_s: [0.0, 0.0]
    safety:
      # the Section 5.1 start lies 0.64 rad (joint 1), 1.02 rad (joint 2) and 9.1 cm off the
      # path: the trips must let that approach happen (on the rig, start on the path and
      # tighten them); they still catch an arm that leaves the path
      following_error_rad: [1.2, 1.5]
      contour_error_m: 0.15
      torque_limit_nm: [80.0, 20.0]  # at most the actuator limit (plant.torque_limit_nm)

contour_sim:
  ros__parameters:
    simulation:
      mode: sampled
      duration_s: 3.0
      log_period_s: 1.0e-3
      command_delay_s: 0.0         # sample -> torque delay, whole sub-steps (docs/results.md)
    metrics:
      transient_cut_s: 0.5
