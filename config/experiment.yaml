# The paper's Section 5.2 experiment gain set, for the real rig (and the simulated plant).
# The gains are printed without units and are far too small to be N m: they are in the rig's
# command units (the motion card's torque-command output). controller.gain_scale_nm_per_unit
# converts them: every torque-producing gain is multiplied by it (docs/model.md, "Experiment
# gains"). Its value is NOT given in the paper: measure it on the rig before running a
# controller (docs/hardware.md, "Calibrating the command scale"); 1.0 treats the units as N m.
# The paper's rig sampled 30001 points in 3 s (a 10 kHz loop); ours runs the 1 kHz that a Python
# CAN master sustains (loop.rate_hz; docs/hardware.md), and contour_sim simulates that loop.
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
      rate_hz: 1000.0         # the rig loop (SYNC period); the paper sampled at 10 kHz
      executor: events        # free run over DDS: single_threaded answered half the states
                              # at 1 kHz on a 2-vCPU PC (docs/results.md, "Loop delay")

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
    # The rig: CANopen CiA 402 drives (docs/hardware.md). rig.launch.py bridge:=can|serial|sim
    # replaces backend.type; every value below is the loader's default, written out so the
    # rig's own values replace them here (set node ids, bit rate and drive units to the rig).
    backend:
      type: can                    # can | serial | sim (the simulated stand-in below)
      mode: free_run               # the rig runs on the wall clock (lockstep: sim backend only)
      drive:                       # transmission and drive units: MEASURE/SET for the rig
        gear_ratio: [1.0, 1.0]                  # motor rev per joint rev
        encoder_counts_per_rev: [10000, 10000]  # 2500 lines x 4 (quadrature), at the motor
        rated_torque_nm: [10.0, 10.0]           # motor rated torque = 1000 per-mille (0x6076)
        # drive torque limit (0x6072): 8000 / 2000 per-mille of 10 N m = 80 / 20 N m at the
        # joints, the plant's limit; safety.torque_limit_nm may not exceed it (the loader checks)
        max_torque_permille: [8000, 2000]
        velocity_units_per_rev_s: [10000.0, 10000.0]  # drive velocity units per motor rev/s
        polarity: [1, 1]                        # +1 / -1: joint direction against the motor
        position_offset_rad: [0.0, 0.0]         # joint angle at motor count 0
      can:
        interface: socketcan                    # python-can interface (tests: virtual)
        channels: [can0, can0]                  # per joint: both drives on can0
        bitrate: 1000000                        # must match the drives and `ip link` (1 Mbit/s)
        node_ids: [1, 2]                        # CANopen node ids of joint 1, joint 2
        op_mode: cst                            # cyclic synchronous torque (10) | pt (4)
        configure_pdos: true                    # map the PDOs by SDO at start
        response_timeout_s: 0.01                # wait for the TPDOs after each SYNC
        missed_feedback_limit: 3                # SYNC periods without feedback -> fault
        enable_max_cycles: 200                  # CiA 402 state machine steps to enable
        sdo_timeout_s: 0.5
        # loss of the master (docs/hardware.md "Loss of the host"): the cycle beats as node
        # 127; each drive gets 0x1016 = (127 << 16) | 100 ms and 0x6007 = 3 (quick stop)
        master_node_id: 127                     # must differ from node_ids
        heartbeat_timeout_s: 0.1                # drive's consumer time: 2 x command_timeout_s
        comm_loss_action: quick_stop            # quick_stop (3) | disable_voltage (2) | fault (1)
        # drive units: the backend reads each drive's 0x6076 rated torque, 0x608F encoder
        # resolution and 0x6091 gear ratio and refuses to start if one differs from
        # backend.drive above; true writes backend.drive's values to the drives first
        write_scaling: false
        # identity check (0x1018 sub 1 vendor id, sub 2 product code) per joint: the drive
        # at each node id must report these, which catches swapped node ids; 0: not checked
        vendor_ids: [0, 0]
        product_codes: [0, 0]
      serial:                                   # bridge:=serial (motion card)
        port: /dev/ttyACM0                      # any pyserial URL
        baudrate: 1000000                       # >= 1 Mbaud for 1 kHz (docs/hardware.md)
        response_timeout_s: 0.01
        missed_feedback_limit: 3
        card_watchdog_ms: 100                   # card's own clock: no TORQUE for 100 ms -> off
        enable_timeout_s: 0.5
      sim:                                      # bridge:=sim: the rig's simulated stand-in
        substeps: 10                            # RK4 sub-steps of 1e-4 s per loop period
        initial_position_rad: [0.3, 0.3]        # the Section 5.1 start
        initial_velocity_rad_s: [0.0, 0.0]
    safety:
      # the Section 5.1 start lies 0.64 rad (joint 1), 1.02 rad (joint 2) and 9.1 cm off the
      # path: the trips must let that approach happen (on the rig, start on the path and
      # tighten them); they still catch an arm that leaves the path
      following_error_rad: [1.2, 1.5]
      contour_error_m: 0.15
      command_timeout_s: 0.05      # wall-clock watchdog: 50 periods without a command
      torque_limit_nm: [80.0, 20.0]  # = plant.torque_limit_nm
      position_min_rad: [-3.15, -3.15]
      position_max_rad: [3.15, 3.15]

contour_sim:
  ros__parameters:
    simulation:
      mode: sampled
      duration_s: 3.0
      log_period_s: 1.0e-3
      command_delay_s: 0.0         # sample -> torque delay, whole sub-steps (docs/results.md)
    metrics:
      transient_cut_s: 0.5
