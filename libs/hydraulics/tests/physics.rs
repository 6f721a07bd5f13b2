//! Physics checks of the plant against analytic answers (plant-model.md).

use limbact_hydraulics::{LoadCondition, Mechanics, Plant, PlantParams};

fn params(mechanics: Mechanics, load: LoadCondition) -> PlantParams {
    PlantParams {
        mechanics,
        load,
        ..PlantParams::default()
    }
}

const PERIOD_S: f64 = 1.0e-3;

#[test]
fn blocked_actuator_with_zero_command_settles_at_the_null_pressure() {
    let p = params(Mechanics::Rigid, LoadCondition::Blocked);
    let null = p.null_pressure_pa();
    let mut plant = Plant::new(p).unwrap();
    // from the initial state it stays there exactly
    plant.advance(0.0, 0.2).unwrap();
    let o = plant.outputs();
    assert_eq!(o.chamber_pressure_a_pa, null);
    assert_eq!(o.chamber_pressure_b_pa, null);
    // disturbed by a pulse, it returns to it
    plant.advance(2.0, 0.05).unwrap();
    let disturbed = plant.outputs();
    assert!(
        (disturbed.chamber_pressure_a_pa - null).abs() > 5.0e5,
        "{disturbed:?}"
    );
    plant.advance(0.0, 15.0).unwrap();
    let o = plant.outputs();
    assert!(
        (o.chamber_pressure_a_pa - null).abs() < 1.0e3,
        "P_A = {}",
        o.chamber_pressure_a_pa
    );
    assert!(
        (o.chamber_pressure_b_pa - null).abs() < 1.0e3,
        "P_B = {}",
        o.chamber_pressure_b_pa
    );
}

#[test]
fn unequal_underlaps_settle_at_the_analytic_null_pressure() {
    // Kv1·√(P_S − p) = Kv2·√(p − P_T)  ⇒  p = (d1²·P_S + d2²·P_T)/(d1² + d2²)
    let mut p = params(Mechanics::Rigid, LoadCondition::Blocked);
    p.valve.underlap_m = [6.0e-6, 4.0e-6, 5.0e-6, 5.0e-6];
    p.actuator.leakage_m3_per_s_pa = 0.0;
    p.tank_pressure_pa = 2.0e5;
    let (d1, d2) = (6.0e-6_f64, 4.0e-6_f64);
    let expected =
        (d1 * d1 * p.supply_pressure_pa + d2 * d2 * p.tank_pressure_pa) / (d1 * d1 + d2 * d2);
    let mut plant = Plant::new(p).unwrap();
    plant.advance(0.0, 20.0).unwrap();
    let o = plant.outputs();
    assert!(
        (o.chamber_pressure_a_pa - expected).abs() < 2.0e3,
        "P_A = {} expected {expected}",
        o.chamber_pressure_a_pa
    );
    assert!((o.valve_flow_a_m3_s).abs() < 1.0e-9);
}

#[test]
fn a_closed_hose_holds_its_volume() {
    // an overlapped valve at null closes every port; with no leakage and the actuator blocked the
    // fluid in line A + chamber A is trapped while pressure waves slosh in the hose.
    let mut p = params(Mechanics::Rigid, LoadCondition::Blocked);
    p.valve.underlap_m = [-2.0e-6; 4];
    p.actuator.leakage_m3_per_s_pa = 0.0;
    let mut plant = Plant::new(p).unwrap();
    plant.advance(2.0, 0.02).unwrap();
    plant.advance(0.0, 0.06).unwrap();
    let o = plant.outputs();
    assert!(
        o.spool_position_m.abs() < 1.0e-6,
        "spool not closed: {}",
        o.spool_position_m
    );
    let start = plant.stored_volume_a_m3();
    let (hose_a, _) = plant.hose_pressures_pa();
    let spread_start = hose_a.iter().cloned().fold(f64::MIN, f64::max)
        - hose_a.iter().cloned().fold(f64::MAX, f64::min);
    assert!(spread_start > 1.0e4, "no wave to slosh: {spread_start}");
    for _ in 0..1000 {
        plant.advance(0.0, PERIOD_S).unwrap();
        let v = plant.stored_volume_a_m3();
        assert!(
            (v - start).abs() <= 1.0e-12 * start.abs(),
            "stored volume drifted: {start} → {v}"
        );
    }
}

fn first_crossing(times: &[f64], values: &[f64], level: f64) -> f64 {
    for i in 1..values.len() {
        if values[i - 1] < level && values[i] >= level {
            let f = (level - values[i - 1]) / (values[i] - values[i - 1]);
            return times[i - 1] + f * (times[i] - times[i - 1]);
        }
    }
    panic!("level {level} never crossed");
}

#[test]
fn hose_transport_delay_is_about_length_over_wave_speed() {
    let mut p = params(Mechanics::Rigid, LoadCondition::Blocked);
    p.hose.segments = 16;
    p.integration.step_s = 5.0e-5;
    let delay_expected = p.hose.length_m / p.wave_speed_m_s();
    let null = p.null_pressure_pa();
    let mut plant = Plant::new(p).unwrap();
    let (mut t, mut port, mut chamber) = (vec![], vec![], vec![]);
    for _ in 0..400 {
        plant.advance(10.0, 5.0e-5).unwrap();
        let o = plant.outputs();
        t.push(o.time_s);
        port.push(o.port_pressure_a_pa - null);
        chamber.push(o.chamber_pressure_a_pa - null);
    }
    // the front: half of the port's rise at the moment the port has risen by 5 bar
    let level = 2.5e5;
    let delay = first_crossing(&t, &chamber, level) - first_crossing(&t, &port, level);
    assert!(
        (delay - delay_expected).abs() < 0.2 * delay_expected,
        "delay {delay} s, expected ≈ {delay_expected} s"
    );
}

#[test]
fn spring_and_load_oscillate_at_the_square_root_of_k_over_j() {
    let mut p = params(Mechanics::Seha, LoadCondition::Free);
    // actuator held by friction, load frictionless
    p.actuator.friction.static_torque_nm = 1.0e4;
    p.actuator.friction.coulomb_torque_nm = 1.0e4;
    p.load_body.friction.static_torque_nm = 0.0;
    p.load_body.friction.coulomb_torque_nm = 0.0;
    p.load_body.friction.viscous_nm_s_per_rad = 0.0;
    let expected_hz = (p.spring.stiffness_nm_per_rad / p.load_body.inertia_kg_m2).sqrt()
        / (2.0 * std::f64::consts::PI);
    let mut plant = Plant::new(p).unwrap();
    plant.place_at_rest(0.0, 0.01);
    let mut crossings = vec![];
    let mut previous = plant.outputs().q_load_rad;
    for _ in 0..20_000 {
        plant.advance(0.0, 1.0e-4).unwrap();
        let o = plant.outputs();
        if previous > 0.0 && o.q_load_rad <= 0.0 {
            crossings.push(o.time_s);
        }
        previous = o.q_load_rad;
    }
    assert!(crossings.len() >= 10);
    let period = (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
    let f = 1.0 / period;
    assert!(
        (f - expected_hz).abs() < 0.01 * expected_hz,
        "{f} Hz, expected {expected_hz} Hz"
    );
    assert_eq!(plant.outputs().q_act_rad, 0.0);
}

fn seha_with_held_actuator(spring_deflection_rad: f64) -> Plant {
    let mut p = params(Mechanics::Seha, LoadCondition::Free);
    p.actuator.friction.static_torque_nm = 1.0e4;
    p.actuator.friction.coulomb_torque_nm = 1.0e4;
    let mut plant = Plant::new(p).unwrap();
    plant.place_at_rest(spring_deflection_rad, 0.0);
    plant
}

#[test]
fn stiction_holds_below_the_breakaway_torque_without_chatter() {
    // load T_s = 0.5 N·m; spring torque 250·0.0019 = 0.475 N·m
    let mut plant = seha_with_held_actuator(0.0019);
    for _ in 0..2000 {
        plant.advance(0.0, PERIOD_S).unwrap();
        let o = plant.outputs();
        assert_eq!(o.q_load_rad, 0.0);
        assert_eq!(o.qd_load_rad_s, 0.0);
        assert!(o.load_stuck);
    }
    assert_eq!(plant.breakaways()[1], 0);
}

#[test]
fn stiction_breaks_above_the_breakaway_torque_and_sticks_again() {
    // 250·0.0021 = 0.525 N·m > 0.5 N·m
    let mut plant = seha_with_held_actuator(0.0021);
    plant.advance(0.0, 0.01).unwrap();
    assert!(plant.outputs().q_load_rad > 0.0, "did not break away");
    plant.advance(0.0, 2.0).unwrap();
    let o = plant.outputs();
    assert!(o.load_stuck, "the load should have stuck again");
    assert_eq!(o.qd_load_rad_s, 0.0);
    // it stops where the spring torque is within the breakaway torque, after few slides
    let spring_on_load = 250.0 * (0.0021 - o.q_load_rad);
    assert!(spring_on_load.abs() <= 0.5 + 1e-9, "{spring_on_load}");
    assert!(
        plant.breakaways()[1] < 10,
        "chatter: {} breakaways",
        plant.breakaways()[1]
    );
}

#[test]
fn rigid_body_breaks_away_at_the_summed_static_friction() {
    let p = params(Mechanics::Rigid, LoadCondition::Free);
    let breakaway = p.actuator.friction.static_torque_nm + p.load_body.friction.static_torque_nm;
    let mut plant = Plant::new(p).unwrap();
    let mut torque_at_start = None;
    for _ in 0..20_000 {
        plant.advance(0.02, 1.0e-4).unwrap();
        let o = plant.outputs();
        if o.q_act_rad != 0.0 {
            torque_at_start = Some(o.torque_act_nm);
            break;
        }
        assert!(
            o.torque_act_nm.abs() <= breakaway + 0.05,
            "held beyond breakaway: {}",
            o.torque_act_nm
        );
    }
    let t = torque_at_start.expect("never broke away");
    assert!(
        (t - breakaway).abs() < 0.1,
        "broke away at {t} N·m, expected {breakaway}"
    );
}

#[test]
fn vane_stops_at_the_end_of_its_stroke() {
    let p = params(Mechanics::Rigid, LoadCondition::Free);
    let s = p.actuator.half_stroke_rad;
    let mut plant = Plant::new(p).unwrap();
    plant.advance(10.0, 3.0).unwrap();
    let o = plant.outputs();
    assert_eq!(o.q_act_rad, s);
    assert_eq!(o.q_load_rad, s);
    assert!(plant.end_stop_hits() > 0);
    assert!(o.qd_act_rad_s <= 0.0);
}

#[test]
fn end_stop_hits_count_impacts_not_steps_held_against_the_stop() {
    let p = params(Mechanics::Rigid, LoadCondition::Free);
    let s = p.actuator.half_stroke_rad;
    let mut plant = Plant::new(p).unwrap();
    // 3 s pushed towards +S: it arrives once and is then held there for thousands of RK4 steps
    plant.advance(10.0, 3.0).unwrap();
    assert_eq!(plant.outputs().q_act_rad, s);
    assert_eq!(plant.end_stop_hits(), 1);
    plant.advance(10.0, 1.0).unwrap();
    assert_eq!(plant.end_stop_hits(), 1);
    // across to −S: a second impact
    plant.advance(-10.0, 3.0).unwrap();
    assert_eq!(plant.outputs().q_act_rad, -s);
    assert_eq!(plant.end_stop_hits(), 2);
    plant.reset();
    assert_eq!(plant.end_stop_hits(), 0);
}

#[test]
fn the_same_inputs_give_bit_identical_outputs() {
    let run = || {
        let mut p = params(Mechanics::Seha, LoadCondition::Free);
        p.sensors.noise_enabled = true;
        let mut plant = Plant::new(p).unwrap();
        let mut trace = vec![];
        for k in 0..3000 {
            let u = 2.0 * (k as f64 * 0.01).sin();
            plant.advance(u, PERIOD_S).unwrap();
            let m = plant.measure();
            trace.push((plant.outputs(), m));
        }
        trace
    };
    let a = run();
    let b = run();
    for ((oa, ma), (ob, mb)) in a.iter().zip(&b) {
        assert_eq!(format!("{oa:?}{ma:?}"), format!("{ob:?}{mb:?}"));
    }
}

#[test]
fn reset_returns_to_the_initial_state() {
    let p = params(Mechanics::Seha, LoadCondition::Free);
    let mut plant = Plant::new(p.clone()).unwrap();
    let fresh = Plant::new(p).unwrap().outputs();
    plant.advance(3.0, 0.3).unwrap();
    assert_ne!(plant.outputs(), fresh);
    plant.reset();
    assert_eq!(plant.outputs(), fresh);
}

#[test]
fn sensors_quantise_encoders_and_pressures() {
    let p = params(Mechanics::Seha, LoadCondition::Free);
    let mut plant = Plant::new(p).unwrap();
    plant.advance(1.0, 0.2).unwrap();
    let m = plant.measure();
    let o = plant.outputs();
    let res = 2.0 * std::f64::consts::PI / 65536.0;
    assert!((m.q_act_rad / res - (m.q_act_rad / res).round()).abs() < 1e-6);
    assert!((m.q_act_rad - o.q_act_rad).abs() <= 0.5 * res + 1e-15);
    assert!(
        (m.chamber_pressure_a_pa / 1000.0 - (m.chamber_pressure_a_pa / 1000.0).round()).abs()
            < 1e-9
    );
    assert!((m.chamber_pressure_a_pa - o.chamber_pressure_a_pa).abs() <= 500.0 + 1e-6);
    assert!((m.torque_spring_nm - 250.0 * (m.q_act_rad - m.q_load_rad)).abs() < 1e-12);
}

#[test]
fn reference_parameter_file_loads_into_the_defaults() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../params/plant_sim.yaml");
    let file = limbact_params::ParamsFile::load(path).unwrap();
    let p: PlantParams = file.deserialize_node("/plant_sim").unwrap();
    assert_eq!(p, PlantParams::default());
}

#[test]
fn unknown_or_mistyped_parameters_in_a_file_are_refused() {
    let file = limbact_params::ParamsFile::parse(
        "plant_sim:\n  ros__parameters:\n    valve: {underlap: [1, 2, 3, 4]}\n",
        "x.yaml",
    )
    .unwrap();
    let e = file
        .deserialize_node::<PlantParams>("/plant_sim")
        .unwrap_err()
        .to_string();
    assert!(e.contains("x.yaml") && e.contains("underlap"), "{e}");
    let file = limbact_params::ParamsFile::parse(
        "plant_sim:\n  ros__parameters:\n    supply_pressure_pa: high\n",
        "x.yaml",
    )
    .unwrap();
    let e = file
        .deserialize_node::<PlantParams>("/plant_sim")
        .unwrap_err()
        .to_string();
    assert!(e.contains("supply_pressure_pa"), "{e}");
}
