# Where cross-coupled contour compensation pays (docs/results.md, "Cross-coupling map"): the
# rounded rectangle of config/rounded_rectangle.yaml (lines and arcs, at rest on the path,
# 0.125 m/s) on an arm whose second joint responds 4x slower than its first, e.g. a weaker
# wrist drive or a softer gain set tuned for it, with the paper's fault on joint 1.
# Joint 2's gains are those of the 1 kHz set slowed by 4 the way `contour-sim ccc-study` does
# it (ccc_study.slow_joint2): PID Kp / 16, Ki / 64, Kd / 4; surface c1, c2 / 4 and upsilon / 4
# (every pole of joint 2's linearised loop / 4, its damping kept). The CCC gains are the
# design rule's for this file (ccc_design.design_gains(config, path="parabolic",
# law="antsmc"), docs/model.md 5.2), in eq 42's torque form.
# Reproduce: contour-sim --config config/ccc_slow_joint2.yaml --path parabolic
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
      unit_m: 0.01            # waypoints in centimetres
      x: [22.0, 26.0, 28.0, 28.0, 26.0, 18.0, 16.0, 16.0, 18.0, 22.0]
      y: [8.0, 8.0, 10.0, 14.0, 16.0, 16.0, 14.0, 10.0, 8.0, 8.0]
      segment_types: [line, arc_ccw, line, arc_ccw, line, arc_ccw, line, arc_ccw, line]
      arc_centre_x: [0.0, 26.0, 0.0, 26.0, 0.0, 18.0, 0.0, 18.0, 0.0]   # ignored for lines
      arc_centre_y: [0.0, 10.0, 0.0, 14.0, 0.0, 14.0, 0.0, 10.0, 0.0]
    planner:
      profile: parabolic
      elbow: 1
      timing: speed           # 0.125 m/s along 0.366 m: 2.93 s
      segment_speeds_mps: [0.125]
      blend: acceleration
      max_acceleration_mps2: 2.0   # tangential; arcs add v^2 / R = 0.78 m/s^2 centripetal
      start: rest
      end: rest
      singularity_margin: 0.05
      table_period_s: 0.001
      precompensation:
        mode: none            # none | joint_lead
        lead_time_s: [0.0, 0.0]

controller_node:
  ros__parameters:
    controller:
      type: ccc_antsmc
      model_coriolis: textbook     # the controller's Coriolis model: textbook | paper
      gain_scale_nm_per_unit: 1.0  # the simulation gains are in N m
    pid:                           # omega_n = 40 / 10 rad/s, zeta = 1 on the nominal M11, M22
      kp: [1440.0, 17.0]
      ki: [5760.0, 17.0]
      kd: [72.0, 3.4]
      integral_limit_rad_s: [1.0, 1.0]
    surface:                       # eq (11): surface slope at e = 0 about 119 / 30 1/s
      c1: [5.0, 1.25]
      c2: [5.0, 1.25]
      eta: [0.5, 0.5]
      alpha: 3
      beta: 5
      singularity_threshold_rad: 0.01
    switching:
      upsilon: [180.0, 8.5]        # upsilon_i dt / M_ii = 0.2 / 0.05
      norm: elementwise            # |s| in eq (20)/(26): elementwise | euclidean
    ntsmc:
      uncertainty_bound_nm: 55.0   # a-priori ||phi|| + ||f|| for |dq| <= 2 rad/s (docs/model.md)
    antsmc:
      xi: 2000.0
      adaptive_law: lyapunov       # lyapunov (dK/dt = -xi s) | paper (eq 25 as printed)
      switching_gain: upsilon      # the undefined k-hat of eq (26): upsilon | estimate_norm
      estimate_limit_nm: [60.0, 20.0]
    ccc:                           # eq (41), designed (header): 675 rad/s, zeta 0.7 at m_n 3.96 kg
      kp: 1.8e+6                   # N/m
      kd: 3744.0                   # N s/m
      sign: negative_feedback      # negative_feedback | paper (eq 42 as printed)
      form: torque                 # torque | torque_unintegrated | reference
      force_limit_n: 88.7          # the torque the planned motion leaves unused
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
        initial_position_rad: [-0.596855, 1.891253]   # IK of the path's start: at rest on the path
        initial_velocity_rad_s: [0.0, 0.0]
    safety:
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
