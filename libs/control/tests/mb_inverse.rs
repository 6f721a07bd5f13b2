//! The MB inverse model against the plant's own valve law.

use limbact_control::MbModel;
use limbact_hydraulics::valve::ValveFlowLaw;
use limbact_hydraulics::PlantParams;

fn law(p: &PlantParams) -> ValveFlowLaw {
    ValveFlowLaw {
        orifice_coefficient: p.orifice_coefficient(),
        underlap_m: p.valve.underlap_m,
        stroke_m: p.spool_stroke_m(),
        laminar_pressure_pa: p.valve.laminar_pressure_pa,
        supply_pressure_pa: p.supply_pressure_pa,
        tank_pressure_pa: p.tank_pressure_pa,
    }
}

#[test]
fn reference_model_matches_the_reference_plant() {
    let p = PlantParams::default();
    let m = MbModel::default();
    assert!((m.orifice_coefficient - p.orifice_coefficient()).abs() < 1e-15);
    assert!((m.hose_volume_m3 - p.hose_volume_m3()).abs() < 1e-15);
    m.validate("mb.model").unwrap();
}

#[test]
fn the_model_is_derived_from_the_plant_parameters_not_repeated() {
    assert_eq!(
        MbModel::default(),
        MbModel::from_plant(&PlantParams::default())
    );
    // every value of a changed plant reaches the model
    let mut p = PlantParams::default();
    p.actuator.displacement_m3_per_rad = 2.0e-5;
    p.fluid.bulk_modulus_pa = 1.0e9;
    p.actuator.half_stroke_rad = 1.0;
    p.actuator.dead_volume_m3 = 3.0e-6;
    p.hose.length_m = 2.0;
    p.valve.port_height_m = 2.0e-3;
    p.valve.underlap_m = [1.0e-6, 2.0e-6, 3.0e-6, 4.0e-6];
    p.actuator.leakage_m3_per_s_pa = 1.0e-12;
    p.supply_pressure_pa = 1.0e7;
    p.tank_pressure_pa = 2.0e5;
    p.valve.gain_m_per_v = 4.0e-5;
    p.valve.u_max_v = 5.0;
    let m = MbModel::from_plant(&p);
    let d = MbModel::default();
    assert_eq!(m.displacement_m3_per_rad, 2.0e-5);
    assert_eq!(m.bulk_modulus_pa, 1.0e9);
    assert_eq!(m.half_stroke_rad, 1.0);
    assert_eq!(m.dead_volume_m3, 3.0e-6);
    assert_eq!(m.hose_volume_m3, p.hose_volume_m3());
    assert!((m.hose_volume_m3 / d.hose_volume_m3 - 0.5).abs() < 1e-12);
    assert_eq!(m.orifice_coefficient, p.orifice_coefficient());
    assert_ne!(m.orifice_coefficient, d.orifice_coefficient);
    assert_eq!(m.underlap_m, [1.0e-6, 2.0e-6, 3.0e-6, 4.0e-6]);
    assert_eq!(m.leakage_m3_per_s_pa, 1.0e-12);
    assert_eq!(m.supply_pressure_pa, 1.0e7);
    assert_eq!(m.tank_pressure_pa, 2.0e5);
    assert_eq!(m.valve_gain_m_per_v, 4.0e-5);
    assert_eq!(m.u_max_v, 5.0);
    m.validate("mb.model").unwrap();
}

#[test]
fn the_inverse_reproduces_the_commanded_flow_through_the_valve_law() {
    let p = PlantParams::default();
    let valve = law(&p);
    let m = MbModel::default();
    let mut checked = 0;
    for &(pa, pb) in &[
        (3.5e6, 3.5e6),
        (5.0e6, 2.0e6),
        (1.5e6, 6.0e6),
        (6.2e6, 0.8e6),
    ] {
        for &q in &[-6.0e-5, -1.0e-5, -1.0e-7, 0.0, 2.0e-7, 3.0e-6, 4.0e-5] {
            // iterate as the controller does: the open-port pattern comes from the previous spool position
            let mut x = 0.0;
            for _ in 0..3 {
                x = m.spool_for_flow_sum(q, pa, pb, x).spool_position_m;
            }
            let inv = m.spool_for_flow_sum(q, pa, pb, x);
            if inv.saturation != 0.0 {
                continue;
            }
            let f = valve.flows(inv.spool_position_m, pa, pb);
            let delivered = f.q_a_m3_s + f.q_b_m3_s;
            assert!(
                (delivered - q).abs() < 1e-9 * 1e-5_f64.max(q.abs()) * 1e5,
                "q {q} at ({pa},{pb}): delivered {delivered}, x {}",
                inv.spool_position_m
            );
            checked += 1;
        }
    }
    assert!(checked >= 20, "only {checked} unsaturated cases");
}

#[test]
fn the_inverse_saturates_where_the_valve_cannot_deliver() {
    let m = MbModel::default();
    let inv = m.spool_for_flow_sum(1.0e-3, 3.5e6, 3.5e6, 0.0);
    assert_eq!(inv.saturation, 1.0);
    assert_eq!(inv.spool_position_m, m.valve_gain_m_per_v * m.u_max_v);
    // chamber A at supply and B at tank, ports P→A and B→T only (spool far positive): no drop, no flow
    let inv = m.spool_for_flow_sum(1.0e-5, m.supply_pressure_pa, m.tank_pressure_pa, 1.0e-4);
    assert_eq!(inv.saturation, 1.0);
}

#[test]
fn flow_needed_for_a_pressure_rate_follows_eq_17_with_the_half() {
    let m = MbModel::default();
    let (va, vb) = m.side_volumes_m3(0.0);
    let rate = 1.0e8; // Pa/s
    let q = m.required_flow_sum_m3_s(rate, 0.0, 0.0, 0.0);
    // symmetric: ΔṖ = β·(2/V)·(Q_sum/2) ⇒ Q_sum = V·ΔṖ/β
    assert!((q - va * rate / m.bulk_modulus_pa).abs() < 1e-18);
    assert_eq!(va, vb);
    // displacement and leakage terms
    let q2 = m.required_flow_sum_m3_s(0.0, 1.0e6, 0.0, 0.5);
    assert!((q2 - (2.0 * 1e-5 * 0.5 + 2.0 * 2e-13 * 1e6)).abs() < 1e-18);
}
