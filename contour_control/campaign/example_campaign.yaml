# Example robustness campaign (docs/campaign.md). Run against the 1 kHz base scenario:
#   contour-sim campaign --config config/simulation_1khz.yaml --scenarios 200
# Every value is a sampler: a number (fixed), {uniform: [lo, hi]} or {choice: [v, ...]}.
# Per-joint keys take one sampler (one draw shared by both joints) or a list of two.
# Keys left out keep the base scenario's value from the parameter file.
campaign:
  seed: 2024
  scenarios: 200                     # default count; --scenarios overrides
  fault:                             # eq (9): f_i = scale_i gamma_i(t - T_f) phi_f
    onset_time_s: {uniform: [1.0, 2.0]}            # one onset T_f per run, both joints
    evolution_rate_per_s: {uniform: [5.0, 50.0]}   # sigma
    magnitude_scale: [{uniform: [0.5, 1.5]}, {choice: [0.0, 0.1, 0.2]}]
  uncertainty_scale: {uniform: [0.5, 1.5]}         # multiplies phi of Section 5.1
  model_error:                       # the controller's model against the plant
    mass_scale: [{uniform: [0.8, 1.2]}, {uniform: [0.8, 1.2]}]
    inertia_scale: [{uniform: [0.8, 1.2]}, {uniform: [0.8, 1.2]}]
  initial_state:
    q_rad: [{uniform: [0.25, 0.35]}, {uniform: [0.25, 0.35]}]
    dq_rad_s: [0.0, 0.0]
