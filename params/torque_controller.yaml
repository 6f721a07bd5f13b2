# Torque controller gains (ROS 2 parameter file). Units: SI; see docs/tuning.md for how they were found
# (each loop tuned once on the 50 N·m chirp, as the paper did, with every amplitude required stable).
/**/torque_controller:
  ros__parameters:
    mode: mb                 # seha_pi | mb | mb_feedforward
    period_s: 0.001          # T, read-only
    seha_pi:                 # PI on the spring torque k·(q_act − q_load) (Fig. 3)
      p: 0.5                 # V/(N·m)
      i: 5.0                 # V/(N·m·s)
      d: 0.0
      u_clamp_max: 10.0      # V
      u_clamp_min: -10.0
      antiwindup_strategy: conditional_integration
      tracking_time_constant: 0.0
      d_filter_time_constant_s: 0.002
    mb:                      # model-based controller, eqs. 17–19
      pressure_pi:           # PI of Fig. 4 on ΔP, output ΔṖ demand
        p: 40.0              # 1/s
        i: 300.0             # 1/s²
        d: 0.0
        u_clamp_max: 2.0e9   # Pa/s
        u_clamp_min: -2.0e9
        antiwindup_strategy: conditional_integration
        tracking_time_constant: 0.0
        d_filter_time_constant_s: 0.002
      reference_rate_feedforward: 0.0   # 0 = the paper
      velocity_filter_time_constant_s: 0.005
      model:                 # the controller's own plant model (reference plant)
        displacement_m3_per_rad: 1.0e-5
        bulk_modulus_pa: 2.2e8
        half_stroke_rad: 1.4
        dead_volume_m3: 2.0e-6
        hose_volume_m3: 5.0265482457436686e-05
        orifice_coefficient: 8.774178417182529e-05
        underlap_m: [5.0e-6, 5.0e-6, 5.0e-6, 5.0e-6]
        leakage_m3_per_s_pa: 2.0e-13
        supply_pressure_pa: 7.0e6
        tank_pressure_pa: 0.0
        valve_gain_m_per_v: 5.0e-5
        u_max_v: 10.0
    mb_feedforward:          # beyond the paper (docs/beyond-the-paper.md): MB loop with ΔṖ_r feed-forward
      pressure_pi:           # PI on ΔP, output ΔṖ demand (feed-forward added before the clamps)
        p: 40.0              # 1/s
        i: 0.0               # 1/s²
        d: 0.0
        u_clamp_max: 2.0e9   # Pa/s
        u_clamp_min: -2.0e9
        antiwindup_strategy: conditional_integration
        tracking_time_constant: 0.0
        d_filter_time_constant_s: 0.002
      reference_rate_feedforward: 1.0   # weight of ΔṖ_r through the inverse model
      reference_delay_s: 0.0            # τ_r: PI compares ΔP with the reference this long ago, s
      velocity_filter_time_constant_s: 0.005
      model:                 # the controller's own plant model (reference plant)
        displacement_m3_per_rad: 1.0e-5
        bulk_modulus_pa: 2.2e8
        half_stroke_rad: 1.4
        dead_volume_m3: 2.0e-6
        hose_volume_m3: 5.0265482457436686e-05
        orifice_coefficient: 8.774178417182529e-05
        underlap_m: [5.0e-6, 5.0e-6, 5.0e-6, 5.0e-6]
        leakage_m3_per_s_pa: 2.0e-13
        supply_pressure_pa: 7.0e6
        tank_pressure_pa: 0.0
        valve_gain_m_per_v: 5.0e-5
        u_max_v: 10.0
