//! The forearm on the load side (`load: arm`): frequency, damping, reflex delay and the
//! interaction-torque identity, against analytic answers.

use limbact_hydraulics::params::FrictionParams;
use limbact_hydraulics::{LoadCondition, Mechanics, Plant, PlantParams};

/// SEHA with the arm, the load bearing frictionless, the actuator held by its stiction (the spring
/// torque stays below T_s), no reach, an ideal interaction-torque sensor.
fn seha_with_arm() -> PlantParams {
    let mut p = PlantParams {
        mechanics: Mechanics::Seha,
        load: LoadCondition::Arm,
        ..PlantParams::default()
    };
    p.load_body.friction = FrictionParams {
        static_torque_nm: 0.0,
        coulomb_torque_nm: 0.0,
        stribeck_velocity_rad_s: 0.05,
        viscous_nm_s_per_rad: 0.0,
    };
    p.arm.reach_amplitude_rad = 0.0;
    p.arm.torque_sensor_noise_sd_nm = 0.0;
    p.arm.torque_sensor_resolution_nm = 0.0;
    p
}

/// Simulates 1 ms periods with the valve closed from the load at `q0`, returns (t, q_load).
fn free_response(p: PlantParams, q0: f64, seconds: f64) -> Vec<(f64, f64)> {
    let mut plant = Plant::new(p).unwrap();
    plant.place_at_rest(0.0, q0);
    let n = (seconds / 1e-3).round() as usize;
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        plant.advance(0.0, 1e-3).unwrap();
        let o = plant.outputs();
        assert!(
            o.actuator_stuck,
            "the actuator must stay held by its stiction"
        );
        out.push((o.time_s, o.q_load_rad));
    }
    out
}

/// Times of the upward zero crossings (linear interpolation).
fn upward_crossings(x: &[(f64, f64)]) -> Vec<f64> {
    x.windows(2)
        .filter(|w| w[0].1 < 0.0 && w[1].1 >= 0.0)
        .map(|w| w[0].0 + (w[1].0 - w[0].0) * (-w[0].1) / (w[1].1 - w[0].1))
        .collect()
}

#[test]
fn undamped_arm_on_the_spring_rings_at_sqrt_k_over_j() {
    let mut p = seha_with_arm();
    p.arm.damping_nm_s_per_rad = 0.0;
    p.arm.reflex_velocity_gain_nm_s_per_rad = 0.0;
    let k = p.spring.stiffness_nm_per_rad + p.arm.stiffness_nm_per_rad;
    let j = p.load_body.inertia_kg_m2 + p.arm.inertia_kg_m2;
    let expected_hz = (k / j).sqrt() / (2.0 * std::f64::consts::PI);
    let x = free_response(p, 0.01, 2.0);
    let c = upward_crossings(&x);
    assert!(c.len() > 8);
    let measured_hz = (c.len() - 1) as f64 / (c[c.len() - 1] - c[0]);
    println!("spring + arm mode: {measured_hz:.4} Hz, expected {expected_hz:.4} Hz");
    assert!((measured_hz / expected_hz - 1.0).abs() < 2e-3);
    // no damping anywhere: the amplitude (energy) is kept
    let late = x[1500..].iter().map(|s| s.1.abs()).fold(0.0, f64::max);
    assert!((late / 0.01 - 1.0).abs() < 0.01, "late amplitude {late}");
}

#[test]
fn arm_damping_gives_the_analytic_decay() {
    let mut p = seha_with_arm();
    p.arm.reflex_velocity_gain_nm_s_per_rad = 0.0;
    p.arm.damping_nm_s_per_rad = 1.5;
    let j = p.load_body.inertia_kg_m2 + p.arm.inertia_kg_m2;
    // envelope e^(−σt), σ = B/(2J)
    let sigma = p.arm.damping_nm_s_per_rad / (2.0 * j);
    let x = free_response(p, 0.01, 1.0);
    let peak = |from: usize, to: usize| x[from..to].iter().map(|s| s.1).fold(f64::MIN, f64::max);
    let (a1, a2) = (peak(100, 260), peak(600, 760));
    // the peaks of the two windows are whole periods apart; compare their ratio with e^(−σΔt)
    let t1 = x[100..260]
        .iter()
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap()
        .0;
    let t2 = x[600..760]
        .iter()
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap()
        .0;
    let measured_sigma = (a1 / a2).ln() / (t2 - t1);
    println!("decay rate {measured_sigma:.4} 1/s, expected {sigma:.4} 1/s");
    assert!((measured_sigma / sigma - 1.0).abs() < 0.03);
}

#[test]
fn reflex_answers_one_delay_late() {
    // a kick of the load: the reflex torque must stay 0 for τ_d, then oppose the motion
    let mut p = seha_with_arm();
    p.arm.reflex_delay_s = 0.040;
    let mut plant = Plant::new(p).unwrap();
    plant.place_at_rest(0.0, 0.02);
    let mut first_nonzero = None;
    for _ in 0..100 {
        plant.advance(0.0, 1e-3).unwrap();
        let a = plant.arm_outputs().unwrap();
        if first_nonzero.is_none() && a.reflex_torque_nm.abs() > 1e-9 {
            first_nonzero = Some(plant.time_s());
        }
    }
    let t = first_nonzero.expect("the reflex must answer");
    println!("reflex starts at {:.1} ms", t * 1e3);
    assert!((0.040..=0.0425).contains(&t), "{t}");
}

#[test]
fn interaction_torque_is_arm_inertia_times_acceleration_minus_muscle_torque() {
    let mut p = seha_with_arm();
    p.arm.reach_amplitude_rad = 0.5;
    p.arm.reach_start_s = 0.05;
    let mut plant = Plant::new(p.clone()).unwrap();
    let mut rows = Vec::new();
    for k in 0..600 {
        // some valve activity so that actuator, spring and load all move
        let u = 0.2 * ((k as f64) * 0.02).sin();
        plant.advance(u, 1e-3).unwrap();
        let o = plant.outputs();
        let a = plant.arm_outputs().unwrap();
        rows.push((
            o.q_load_rad,
            a.interaction_torque_nm,
            a.intrinsic_torque_nm + a.reflex_torque_nm,
        ));
    }
    let mut worst = 0.0_f64;
    for k in 1..rows.len() - 1 {
        let acc = (rows[k + 1].0 - 2.0 * rows[k].0 + rows[k - 1].0) / 1e-6;
        let predicted = p.arm.inertia_kg_m2 * acc - rows[k].2;
        worst = worst.max((predicted - rows[k].1).abs());
    }
    let scale = rows.iter().map(|r| r.1.abs()).fold(0.0, f64::max);
    println!("largest mismatch {worst:.2e} N·m of {scale:.2} N·m");
    assert!(scale > 0.5 && worst < 0.02 * scale);
}

#[test]
fn sensor_quantises_and_its_noise_is_seeded() {
    let mut p = seha_with_arm();
    p.arm.torque_sensor_resolution_nm = 0.01;
    p.arm.torque_sensor_noise_sd_nm = 0.05;
    let read = |p: PlantParams| {
        let mut plant = Plant::new(p).unwrap();
        plant.place_at_rest(0.0, 0.01);
        (0..200)
            .map(|_| {
                plant.advance(0.0, 1e-3).unwrap();
                plant.measure_interaction_torque_nm().unwrap()
            })
            .collect::<Vec<_>>()
    };
    let a = read(p.clone());
    assert_eq!(a, read(p.clone()));
    for v in &a {
        assert!(((v / 0.01).round() * 0.01 - v).abs() < 1e-12);
    }
    let mut no_arm = p;
    no_arm.load = LoadCondition::Free;
    let mut plant = Plant::new(no_arm).unwrap();
    assert!(plant.measure_interaction_torque_nm().is_none());
}

#[test]
fn arm_load_parses_and_bad_arm_values_are_refused() {
    assert_eq!("arm".parse::<LoadCondition>().unwrap(), LoadCondition::Arm);
    let mut p = seha_with_arm();
    p.arm.stiffness_nm_per_rad = -1.0;
    let e = Plant::new(p).unwrap_err();
    assert!(e.to_string().contains("arm.stiffness_nm_per_rad"), "{e}");
}
