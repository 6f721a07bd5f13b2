# Reference plant of shared/design/plant-model.md (SI units, pressures gauge).
# ROS 2 parameter file: `plant_sim --ros-args --params-file params/plant_sim.yaml`.
# Nested groups are dotted parameter names, e.g. valve.underlap_m.
/**/plant_sim:
  ros__parameters:
    mechanics: seha            # seha | rigid
    load: blocked              # free | blocked (q_load held at 0; rigid: both held)
    supply_pressure_pa: 7.0e6  # P_S, accumulator, 70 bar
    tank_pressure_pa: 0.0      # P_T
    fluid:
      density_kg_m3: 870.0     # ρ, mineral oil
      viscosity_pa_s: 0.028    # μ, ISO VG 32 at ≈ 40 °C
      bulk_modulus_pa: 2.2e8   # β_eff incl. hose wall compliance
    valve:
      gain_m_per_v: 5.0e-5     # K_ux
      u_max_v: 10.0
      spool_natural_frequency_hz: 300.0
      spool_damping_ratio: 0.7
      port_height_m: 3.0e-3    # h
      discharge_coefficient: 0.61   # C_d
      underlap_m: [5.0e-6, 5.0e-6, 5.0e-6, 5.0e-6]   # d_1..d_4 (P→A, A→T, B→T, P→B)
      laminar_pressure_pa: 1.0e4    # p_lam of the regularised root
    actuator:
      displacement_m3_per_rad: 1.0e-5   # V_r
      half_stroke_rad: 1.4              # S
      leakage_m3_per_s_pa: 2.0e-13      # K_L
      dead_volume_m3: 2.0e-6            # per chamber
      inertia_kg_m2: 2.0e-3             # J_act
      friction:
        static_torque_nm: 3.0
        coulomb_torque_nm: 2.0
        stribeck_velocity_rad_s: 0.05
        viscous_nm_s_per_rad: 0.10
    hose:
      length_m: 4.0
      bore_m: 4.0e-3
      segments: 8
    load_body:
      inertia_kg_m2: 0.10               # J_load
      friction:
        static_torque_nm: 0.5
        coulomb_torque_nm: 0.3
        stribeck_velocity_rad_s: 0.05
        viscous_nm_s_per_rad: 0.02
    spring:
      stiffness_nm_per_rad: 250.0       # k (SEHA)
    sensors:
      encoder_counts_per_rev: 65536
      pressure_resolution_pa: 1000.0
      noise_enabled: false
      noise_seed: 1
      encoder_noise_sd_rad: 9.587379924285257e-5
      pressure_noise_sd_pa: 2000.0
    integration:
      step_s: 1.0e-4                    # RK4; n_seg 16 needs ≈ 5e-5
