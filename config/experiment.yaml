# The paper's Section 5.2 experiment gain set, for the real rig (and the simulated plant).
# The gains are printed without units and are far too small to be N m: they are in the rig's
# command units (the motion card's torque-command output). controller.gain_scale_nm_per_unit
# converts them: every torque-producing gain is multiplied by it (docs/model.md, "Experiment
# gains"). Its value is NOT given in the paper: measure it on the rig before running a
# controller (docs/hardware.md, "Calibrating the command scale"); 1.0 treats the units as N m.
# The rig sampled 30001 points in 3 s: a 10 kHz loop (control_period_s 1e-4).
/**:
  ros__parameters:
    arm:
      masses_kg: [1.0, 1.0]
      link_lengths_m: [0.2, 0.2]
      com_distances_m: [0.1, 0.1]
      inertias_kgm2: [0.64, 0.16]
      gravity_mps2: 9.8
      joint_names: [joint1, joint2]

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
      gain_scale_nm_per_unit: 1.0  # rig command units -> N m: MEASURE on the rig
    pid:                           # Section 5.2
      kp: [3.5, 0.8]
      ki: [0.09, 0.012]
      kd: [0.15, 0.1]
      integral_limit_rad_s: [1.0, 1.0]
    surface:                       # eq (11), Section 5.2
      c1: [12.05, 12.02]
      c2: [0.5, 5.5]
      eta: [0.5, 0.5]
      alpha: 3
      beta: 5
      singularity_threshold_rad: 0.001
    switching:
      upsilon: [40.5, 42.2]
      norm: elementwise            # |s| in eq (20)/(26): elementwise | euclidean
    ntsmc:
      uncertainty_bound_nm: 55.0   # a-priori ||phi|| + ||f|| for |dq| <= 2 rad/s (docs/model.md)
    antsmc:
      xi: 5.0
      adaptive_law: lyapunov       # lyapunov (dK/dt = -xi s) | paper (eq 25 as printed)
      switching_gain: upsilon      # the undefined k-hat of eq (26): upsilon | estimate_norm
      estimate_limit_nm: [100.0, 100.0]
    ccc:                           # eq (41): Kp [N/m], Kd [N s/m]
      kp: 0.5
      kd: 0.02
      sign: negative_feedback      # negative_feedback | paper (eq 42 as printed)
    model_error:
      mass_scale: [1.0, 1.0]
      inertia_scale: [1.0, 1.0]

bridge_node:
  ros__parameters:
    plant:
      coriolis: textbook
      torque_saturation: true
      torque_limit_nm: [80.0, 20.0]
    uncertainty:
      scale: 1.0
    fault:
      onset_time_s: [1.5, 1.5]
      evolution_rate_per_s: [10.0, 10.0]   # not given in the paper (docs/model.md)
      magnitude_scale: [0.0, 0.0]          # no injected fault on the rig (Section 5.2)

contour_sim:
  ros__parameters:
    simulation:
      mode: sampled
      duration_s: 3.0
      integration_step_s: 1.0e-4   # plant RK4 sub-step
      control_period_s: 1.0e-4     # the rig's 10 kHz sampling (30001 points in 3 s)
      log_period_s: 1.0e-3
      initial_q_rad: [0.3, 0.3]
      initial_dq_rad_s: [0.0, 0.0]
    metrics:
      transient_cut_s: 0.5
