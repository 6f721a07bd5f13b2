# Position controller gains (ROS 2 parameter file); see docs/tuning.md. mb_cascade and mb_trajectory are tuned on
# every step size at once (issue 23); the paper's mb_cascade set is position_controller_paper_mb.yaml.
/**/position_controller:
  ros__parameters:
    mode: mb_cascade         # seha_pi | seha_cascade | mb_cascade | mb_trajectory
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
    mb_cascade:              # PI (+ D on the measurement) → MB torque loop (Fig. 7); issue 23 gains, tuned on every step size
      p: 600.0               # N·m/rad
      i: 500.0               # N·m/(rad·s)
      d: 25.0                # N·m·s/rad
      u_clamp_max: 60.0      # N·m
      u_clamp_min: -60.0
      antiwindup_strategy: conditional_integration
      tracking_time_constant: 0.0
      d_filter_time_constant_s: 0.002
    mb_cascade_friction:     # T̂_f·tanh(e/e_f) added to mb_cascade's torque reference (0 N·m = the paper's cascade)
      torque_nm: 3.0         # N·m, between the Coulomb (2.3) and breakaway (3.5) torque of the reference plant
      error_band_rad: 0.005  # rad
    mb_trajectory:           # beyond the paper (docs/beyond-the-paper.md): trajectory + inverse-model FF → mb_feedforward
      pid:                   # on the tracking error q_ref(t − τ_d) − q_load (D on its rate)
        p: 750.0             # N·m/rad
        i: 500.0             # N·m/(rad·s)
        d: 20.0              # N·m·s/rad
        u_clamp_max: 65.0    # N·m, whole torque reference (feed-forward included)
        u_clamp_min: -65.0
        antiwindup_strategy: conditional_integration
        tracking_time_constant: 0.0
        d_filter_time_constant_s: 0.002
      trajectory:            # minimum-jerk segment per set-point change
        min_duration_s: 0.036
        max_velocity_rad_s: 6.0
        max_acceleration_rad_s2: 280.0
        max_jerk_rad_s3: 1.0e5
      shaper:                # ZV shaper for the hose mode; 0 Hz = off (measured: not needed with the line inverse)
        frequency_hz: 0.0
        damping_ratio: 0.05
      feedback_delay_s: 0.007             # τ_d ≈ hose wave delay L/c
      inertia_kg_m2: 0.102                # J_act + J_load
      coulomb_torque_nm: 1.75             # below the plant's 2.3 N·m: the full value overshoots the 10 mrad step (docs/tuning.md)
      viscous_nm_s_per_rad: 0.12          # actuator + load f_v
      friction_smoothing_velocity_rad_s: 0.05
      displacement_flow_gain_nm_per_rad: 664.0   # K_h = 2·V_r²/C_h, mid-stroke
      feedback_rate_fraction: 0.0
      friction_compensation:             # T̂_f·tanh(e/e_f) on the tracking error; 0 N·m = off (measured: not needed)
        torque_nm: 0.0
        error_band_rad: 0.001
