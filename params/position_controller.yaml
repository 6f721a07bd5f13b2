# Position controller gains (ROS 2 parameter file); see docs/tuning.md. Tuned once on the 200 mrad step.
/**/position_controller:
  ros__parameters:
    mode: mb_cascade         # seha_pi | seha_cascade | mb_cascade
    period_s: 0.001          # T, read-only
    seha_pi:                 # the paper's PI on q_load straight to the valve (Fig. 6)
      p: 6.0                 # V/rad
      i: 1.0                 # V/(rad·s)
      d: 0.0
      u_clamp_max: 10.0      # V
      u_clamp_min: -10.0
      antiwindup_strategy: conditional_integration
      tracking_time_constant: 0.0
      d_filter_time_constant_s: 0.002
    seha_cascade:            # PID on q_load → torque reference → SEHA torque PI
      p: 200.0               # N·m/rad
      i: 0.0                 # N·m/(rad·s)
      d: 5.0                 # N·m·s/rad, on the measurement
      u_clamp_max: 60.0      # N·m
      u_clamp_min: -60.0
      antiwindup_strategy: conditional_integration
      tracking_time_constant: 0.0
      d_filter_time_constant_s: 0.002
    mb_cascade:              # PI (+ D on the measurement) → MB torque loop (Fig. 7)
      p: 200.0               # N·m/rad
      i: 500.0               # N·m/(rad·s)
      d: 10.0                # N·m·s/rad
      u_clamp_max: 60.0      # N·m
      u_clamp_min: -60.0
      antiwindup_strategy: conditional_integration
      tracking_time_constant: 0.0
      d_filter_time_constant_s: 0.002
