# Diagnostic controller (issue 16, docs/diagnostic-measurement.md): the family, every family's outer-law
# gains (the shipped values of limbact_control::DiagnosticGains) and the torque loop (torque_loop.*,
# named as torque_controller's; for the D-* experiments the scenario sets them, and the gains, to
# the values of its own study so the graph runs what the in-process study runs). Generated with
# `diagnostic_controller --print-params=yaml`.
/**/diagnostic_controller:
  ros__parameters:
    family: mb  # the torque loop under the outer laws: seha (SEHA torque PI), mb (model-based, eq. 19) or mbff (MB with the reference rate fed forward); a change resets the controller (one of: seha, mb, mbff) (live)
    gains:
      mb:
        tracking:
          d: 15.0  # d of the PID on e (on ė = q̇_ref − q̇̂) [N·m·s/rad] (live)
          feedforward:
            coulomb_torque_nm: 2.3  # T̂_c, the Coulomb friction compensated [N·m] (live)
            friction_velocity_rad_s: 0.1  # q̇_ε of the smoothed friction sign tanh(q̇/q̇_ε) [rad/s] (live)
            inertia_kg_m2: 0.102  # Ĵ, the inertia compensated [kg·m²] (live)
            viscous_nm_s_per_rad: 0.12  # f̂_v, the viscous friction compensated [N·m·s/rad] (live)
          i: 0.0  # i of the PID on e [N·m/(rad·s)] (live)
          i_limit_nm: 20.0  # |i-term| limit [N·m] (live)
          interaction_feedforward: 0.0  # w: weight of the measured interaction torque fed forward [N·m/(N·m)] (live)
          lead_s: 0.0  # τ_lead: the feed-forward is evaluated for the trajectory this far ahead (≤ 0.05 s) [s] (live)
          p: 300.0  # p of the PID on e = q_ref − q_load [N·m/rad] (live)
          spring_torque_i: 0.0  # SEHA only: i of the spring-torque PI while tracking [V/(N·m·s)] (live)
          spring_torque_p: 0.0  # SEHA only: p of the spring-torque PI while tracking (p and i both 0: the torque loop's own seha_pi gains) [V/(N·m)] (live)
          torque_limit_nm: 65.0  # |T_r| limit of the torque reference while tracking [N·m] (live)
        transparent:
          acceleration_filter_time_constant_s: 0.01  # time constant of the first-order filter of the velocity's difference (acceleration) [s] (live)
          compensation:
            coulomb_torque_nm: 2.3  # T̂_c, the Coulomb friction compensated [N·m] (live)
            friction_velocity_rad_s: 0.1  # q̇_ε of the smoothed friction sign tanh(q̇/q̇_ε) [rad/s] (live)
            inertia_kg_m2: 0.0  # Ĵ, the inertia compensated [kg·m²] (live)
            viscous_nm_s_per_rad: 0.12  # f̂_v, the viscous friction compensated [N·m·s/rad] (live)
          interaction_i: 500.0  # i on −τ_int [1/s] (live)
          interaction_i_limit_nm: 10.0  # |i-term| limit of the interaction-torque PI [N·m] (live)
          interaction_p: 0.5  # p on −τ_int (N·m of torque reference per N·m of interaction torque) [N·m/(N·m)] (live)
          spring_torque_i: 0.0  # SEHA only: i of the spring-torque PI while transparent [V/(N·m·s)] (live)
          spring_torque_p: 0.0  # SEHA only: p of the spring-torque PI while transparent (p and i both 0: the torque loop's own seha_pi gains) [V/(N·m)] (live)
          valve_velocity_feedforward_v_s_per_rad: 0.0  # valve command added per rad/s of the filtered load velocity: the valve is nearly a velocity source, so the SEHA actuator follows the arm without first deflecting the spring (0 for MB and MBFF, whose inverse model already delivers the displacement flow 2·V_r·q̇) [V·s/rad] (live)
          velocity_filter_time_constant_s: 0.005  # time constant of the first-order filter of the encoder velocity [s] (live)
      mbff:
        tracking:
          d: 15.0  # d of the PID on e (on ė = q̇_ref − q̇̂) [N·m·s/rad] (live)
          feedforward:
            coulomb_torque_nm: 2.3  # T̂_c, the Coulomb friction compensated [N·m] (live)
            friction_velocity_rad_s: 0.1  # q̇_ε of the smoothed friction sign tanh(q̇/q̇_ε) [rad/s] (live)
            inertia_kg_m2: 0.102  # Ĵ, the inertia compensated [kg·m²] (live)
            viscous_nm_s_per_rad: 0.12  # f̂_v, the viscous friction compensated [N·m·s/rad] (live)
          i: 500.0  # i of the PID on e [N·m/(rad·s)] (live)
          i_limit_nm: 20.0  # |i-term| limit [N·m] (live)
          interaction_feedforward: 0.0  # w: weight of the measured interaction torque fed forward [N·m/(N·m)] (live)
          lead_s: 0.007  # τ_lead: the feed-forward is evaluated for the trajectory this far ahead (≤ 0.05 s) [s] (live)
          p: 300.0  # p of the PID on e = q_ref − q_load [N·m/rad] (live)
          spring_torque_i: 0.0  # SEHA only: i of the spring-torque PI while tracking [V/(N·m·s)] (live)
          spring_torque_p: 0.0  # SEHA only: p of the spring-torque PI while tracking (p and i both 0: the torque loop's own seha_pi gains) [V/(N·m)] (live)
          torque_limit_nm: 65.0  # |T_r| limit of the torque reference while tracking [N·m] (live)
        transparent:
          acceleration_filter_time_constant_s: 0.01  # time constant of the first-order filter of the velocity's difference (acceleration) [s] (live)
          compensation:
            coulomb_torque_nm: 2.3  # T̂_c, the Coulomb friction compensated [N·m] (live)
            friction_velocity_rad_s: 0.1  # q̇_ε of the smoothed friction sign tanh(q̇/q̇_ε) [rad/s] (live)
            inertia_kg_m2: 0.05  # Ĵ, the inertia compensated [kg·m²] (live)
            viscous_nm_s_per_rad: 0.12  # f̂_v, the viscous friction compensated [N·m·s/rad] (live)
          interaction_i: 300.0  # i on −τ_int [1/s] (live)
          interaction_i_limit_nm: 10.0  # |i-term| limit of the interaction-torque PI [N·m] (live)
          interaction_p: 0.3  # p on −τ_int (N·m of torque reference per N·m of interaction torque) [N·m/(N·m)] (live)
          spring_torque_i: 0.0  # SEHA only: i of the spring-torque PI while transparent [V/(N·m·s)] (live)
          spring_torque_p: 0.0  # SEHA only: p of the spring-torque PI while transparent (p and i both 0: the torque loop's own seha_pi gains) [V/(N·m)] (live)
          valve_velocity_feedforward_v_s_per_rad: 0.0  # valve command added per rad/s of the filtered load velocity: the valve is nearly a velocity source, so the SEHA actuator follows the arm without first deflecting the spring (0 for MB and MBFF, whose inverse model already delivers the displacement flow 2·V_r·q̇) [V·s/rad] (live)
          velocity_filter_time_constant_s: 0.005  # time constant of the first-order filter of the encoder velocity [s] (live)
      seha:
        tracking:
          d: 5.0  # d of the PID on e (on ė = q̇_ref − q̇̂) [N·m·s/rad] (live)
          feedforward:
            coulomb_torque_nm: 0.3  # T̂_c, the Coulomb friction compensated [N·m] (live)
            friction_velocity_rad_s: 0.1  # q̇_ε of the smoothed friction sign tanh(q̇/q̇_ε) [rad/s] (live)
            inertia_kg_m2: 0.1  # Ĵ, the inertia compensated [kg·m²] (live)
            viscous_nm_s_per_rad: 0.02  # f̂_v, the viscous friction compensated [N·m·s/rad] (live)
          i: 0.0  # i of the PID on e [N·m/(rad·s)] (live)
          i_limit_nm: 20.0  # |i-term| limit [N·m] (live)
          interaction_feedforward: 1.0  # w: weight of the measured interaction torque fed forward [N·m/(N·m)] (live)
          lead_s: 0.0  # τ_lead: the feed-forward is evaluated for the trajectory this far ahead (≤ 0.05 s) [s] (live)
          p: 100.0  # p of the PID on e = q_ref − q_load [N·m/rad] (live)
          spring_torque_i: 0.0  # SEHA only: i of the spring-torque PI while tracking [V/(N·m·s)] (live)
          spring_torque_p: 0.0  # SEHA only: p of the spring-torque PI while tracking (p and i both 0: the torque loop's own seha_pi gains) [V/(N·m)] (live)
          torque_limit_nm: 65.0  # |T_r| limit of the torque reference while tracking [N·m] (live)
        transparent:
          acceleration_filter_time_constant_s: 0.01  # time constant of the first-order filter of the velocity's difference (acceleration) [s] (live)
          compensation:
            coulomb_torque_nm: 0.3  # T̂_c, the Coulomb friction compensated [N·m] (live)
            friction_velocity_rad_s: 0.1  # q̇_ε of the smoothed friction sign tanh(q̇/q̇_ε) [rad/s] (live)
            inertia_kg_m2: 0.1  # Ĵ, the inertia compensated [kg·m²] (live)
            viscous_nm_s_per_rad: 0.02  # f̂_v, the viscous friction compensated [N·m·s/rad] (live)
          interaction_i: 0.0  # i on −τ_int [1/s] (live)
          interaction_i_limit_nm: 10.0  # |i-term| limit of the interaction-torque PI [N·m] (live)
          interaction_p: 0.2  # p on −τ_int (N·m of torque reference per N·m of interaction torque) [N·m/(N·m)] (live)
          spring_torque_i: 40.0  # SEHA only: i of the spring-torque PI while transparent [V/(N·m·s)] (live)
          spring_torque_p: 0.1  # SEHA only: p of the spring-torque PI while transparent (p and i both 0: the torque loop's own seha_pi gains) [V/(N·m)] (live)
          valve_velocity_feedforward_v_s_per_rad: 0.0  # valve command added per rad/s of the filtered load velocity: the valve is nearly a velocity source, so the SEHA actuator follows the arm without first deflecting the spring (0 for MB and MBFF, whose inverse model already delivers the displacement flow 2·V_r·q̇) [V·s/rad] (live)
          velocity_filter_time_constant_s: 0.005  # time constant of the first-order filter of the encoder velocity [s] (live)
    joint_prefix: elbow_  # expected joint names: <prefix>actuator, <prefix>load
    safety:
      command_timeout_s: 0.1  # the reference timeout: a reference older than this (by its stamp, against the state's stamp) is late, and the controller holds (Stop 2) until a fresh one arrives [s] (live)
      hold_ramp_time_s: 0.2  # torque loop in a hold: its last valid reference ramps to zero over this time, then the safe output (0 V) until a fresh reference resumes (the position loop holds its last valid reference and does not ramp) [s] (live)
      rearm_window: 0.02  # arming and resuming: the first reference followed after start, reset, e-stop or a hold must be within this of the measured value (N·m for torque controllers, rad for position controllers) [rad] (live)
    thread_priority: 50  # realtime mode only: SCHED_FIFO priority of all the node's threads (0 = the normal scheduler); refused by the system → normal scheduler and a warning (0 ≤ value ≤ 99)
    time_mode: lockstep  # lockstep: simulation stepped by the plant, deterministic; realtime: 1 kHz wall-clock timer (one of: lockstep, realtime)
    torque_loop:
      mb:
        model:
          bulk_modulus_pa: 220000000.0  # model β_eff, effective bulk modulus [Pa] (live)
          dead_volume_m3: 2e-6  # model dead volume per chamber [m³] (live)
          displacement_m3_per_rad: 1e-5  # model V_r, displaced volume per radian [m³/rad] (live)
          half_stroke_rad: 1.4  # model S, half stroke [rad] (live)
          hose_volume_m3: 5.0265482457436686e-5  # model volume of one hose (it is compressed with its chamber) [m³] (live)
          leakage_m3_per_s_pa: 2e-13  # model K_L, internal leakage coefficient [m³/(s·Pa)] (live)
          orifice_coefficient: 8.774178417182529e-5  # model K_c = h·C_d·√(2/ρ) (eq. 7) [m²/(s·√Pa)] (live)
          supply_pressure_pa: 7000000.0  # model P_S, supply pressure (gauge) [Pa] (live)
          tank_pressure_pa: 0.0  # model P_T, tank pressure (gauge) [Pa] (live)
          u_max_v: 10.0  # model u_max, largest valve command [V] (live)
          underlap_m: [5e-6, 5e-6, 5e-6, 5e-6]  # model d_1..d_4, underlaps of P→A, A→T, B→T, P→B [m] (4 elements) (live)
          valve_gain_m_per_v: 5e-5  # model K_ux, spool position per volt [m/V] (live)
        pressure_pi:
          antiwindup_strategy: conditional_integration  # what the integrator does while the output is clamped (one of: none, conditional_integration, back_calculation) (live)
          d: 0.0  # derivative gain, on the measurement (0.0 ≤ value ≤ 1.0) (live)
          d_filter_time_constant_s: 0.002  # time constant of the first-order filter on the derivative [s] (live)
          i: 300.0  # integral gain [1/s²] (0.0 ≤ value ≤ 1000000.0 1/s²) (live)
          p: 40.0  # proportional gain [1/s] (0.0 ≤ value ≤ 10000.0 1/s) (live)
          tracking_time_constant: 0.0  # back-calculation time constant T_t; 0 means √(T_i·T_d) or, without D, T_i = p/i [s] (live)
          u_clamp_max: 2000000000.0  # upper clamp of the output [Pa/s] (-100000000000.0 ≤ value ≤ 100000000000.0 Pa/s) (live)
          u_clamp_min: -2000000000.0  # lower clamp of the output [Pa/s] (-100000000000.0 ≤ value ≤ 100000000000.0 Pa/s) (live)
        reference_rate_feedforward: 0.0  # weight of the reference rate ΔṖ_r added to the PI's ΔṖ demand (0 = the paper, 1 = all of it) (0.0 ≤ value ≤ 1.0) (live)
        velocity_filter_time_constant_s: 0.005  # time constant of the first-order filter on the velocity in the 2·V_r·q̇ term [s] (live)
      mb_feedforward:
        model:
          bulk_modulus_pa: 220000000.0  # model β_eff, effective bulk modulus [Pa] (live)
          dead_volume_m3: 2e-6  # model dead volume per chamber [m³] (live)
          displacement_m3_per_rad: 1e-5  # model V_r, displaced volume per radian [m³/rad] (live)
          half_stroke_rad: 1.4  # model S, half stroke [rad] (live)
          hose_volume_m3: 5.0265482457436686e-5  # model volume of one hose (it is compressed with its chamber) [m³] (live)
          leakage_m3_per_s_pa: 2e-13  # model K_L, internal leakage coefficient [m³/(s·Pa)] (live)
          orifice_coefficient: 8.774178417182529e-5  # model K_c = h·C_d·√(2/ρ) (eq. 7) [m²/(s·√Pa)] (live)
          supply_pressure_pa: 7000000.0  # model P_S, supply pressure (gauge) [Pa] (live)
          tank_pressure_pa: 0.0  # model P_T, tank pressure (gauge) [Pa] (live)
          u_max_v: 10.0  # model u_max, largest valve command [V] (live)
          underlap_m: [5e-6, 5e-6, 5e-6, 5e-6]  # model d_1..d_4, underlaps of P→A, A→T, B→T, P→B [m] (4 elements) (live)
          valve_gain_m_per_v: 5e-5  # model K_ux, spool position per volt [m/V] (live)
        pressure_pi:
          antiwindup_strategy: conditional_integration  # what the integrator does while the output is clamped (one of: none, conditional_integration, back_calculation) (live)
          d: 0.0  # derivative gain, on the measurement (0.0 ≤ value ≤ 1.0) (live)
          d_filter_time_constant_s: 0.002  # time constant of the first-order filter on the derivative [s] (live)
          i: 0.0  # integral gain [1/s²] (0.0 ≤ value ≤ 1000000.0 1/s²) (live)
          p: 40.0  # proportional gain [1/s] (0.0 ≤ value ≤ 10000.0 1/s) (live)
          tracking_time_constant: 0.0  # back-calculation time constant T_t; 0 means √(T_i·T_d) or, without D, T_i = p/i [s] (live)
          u_clamp_max: 2000000000.0  # upper clamp of the output [Pa/s] (-100000000000.0 ≤ value ≤ 100000000000.0 Pa/s) (live)
          u_clamp_min: -2000000000.0  # lower clamp of the output [Pa/s] (-100000000000.0 ≤ value ≤ 100000000000.0 Pa/s) (live)
        reference_delay_s: 0.0  # τ_r: the PI compares ΔP with the reference this long ago [s] (live)
        reference_rate_feedforward: 1.0  # weight of ΔṖ_r in the demand (1 = the full reference rate) (0.0 ≤ value ≤ 1.0) (live)
        velocity_filter_time_constant_s: 0.005  # time constant of the first-order filter on the velocity in the 2·V_r·q̇ term [s] (live)
      mode: mb  # seha_pi (PI on the spring torque, Fig. 3), mb (model-based, eq. 19) or mb_feedforward (beyond the paper, docs/beyond-the-paper.md); a switch resets the integrators (one of: seha_pi, mb, mb_feedforward) (live)
      period_s: 0.001  # controller period T [s]
      seha_pi:
        antiwindup_strategy: conditional_integration  # what the integrator does while the output is clamped (one of: none, conditional_integration, back_calculation) (live)
        d: 0.0  # derivative gain, on the measurement [V·s/(N·m)] (0.0 ≤ value ≤ 1.0 V·s/(N·m)) (live)
        d_filter_time_constant_s: 0.002  # time constant of the first-order filter on the derivative [s] (live)
        i: 5.0  # integral gain [V/(N·m·s)] (0.0 ≤ value ≤ 1000.0 V/(N·m·s)) (live)
        p: 0.5  # proportional gain [V/(N·m)] (0.0 ≤ value ≤ 10.0 V/(N·m)) (live)
        tracking_time_constant: 0.0  # back-calculation time constant T_t; 0 means √(T_i·T_d) or, without D, T_i = p/i [s] (live)
        u_clamp_max: 10.0  # upper clamp of the output [V] (-10.0 ≤ value ≤ 10.0 V) (live)
        u_clamp_min: -10.0  # lower clamp of the output [V] (-10.0 ≤ value ≤ 10.0 V) (live)
    use_sim_time: false  # use the /clock topic as time source instead of the wall clock (live)
