//! Energy balance of the friction at velocity reversals (issue 12, item 3): over every integration
//! step the friction torques do work ≤ 0 on the bodies. A reversal inside a step must not leave the
//! Coulomb/Stribeck part pointing the old way for the rest of the step (it would then push along
//! the motion and inject energy).

use limbact_hydraulics::{LoadCondition, Mechanics, Plant, PlantParams};

struct Balance {
    /// steps in which a sliding body's velocity changed sign
    reversals: usize,
    /// the largest friction work over one of those steps, J
    worst_reversal_step_work_j: f64,
    /// the largest friction work over one integration step, J
    worst_step_work_j: f64,
    /// at the worst step
    worst_at_s: f64,
    total_work_j: f64,
}

/// `mechanics` driven by a valve command u_max·sin(2π·f·t) for 1 s, one integration step at a time.
fn balance(
    mechanics: Mechanics,
    load: LoadCondition,
    amplitude_v: f64,
    frequency_hz: f64,
) -> Balance {
    let p = PlantParams {
        mechanics,
        load,
        ..PlantParams::default()
    };
    let h = p.integration.step_s;
    let mut plant = Plant::new(p).unwrap();
    let mut b = Balance {
        reversals: 0,
        worst_reversal_step_work_j: f64::NEG_INFINITY,
        worst_step_work_j: f64::NEG_INFINITY,
        worst_at_s: 0.0,
        total_work_j: 0.0,
    };
    let velocities = |plant: &Plant| {
        let o = plant.outputs();
        [
            (o.qd_act_rad_s, o.actuator_stuck),
            (o.qd_load_rad_s, o.load_stuck),
        ]
    };
    let mut before = velocities(&plant);
    let steps = (1.0 / h).round() as usize;
    for k in 0..steps {
        let t = k as f64 * h;
        let u = amplitude_v * (2.0 * std::f64::consts::PI * frequency_hz * t).sin();
        plant.advance(u, h).unwrap();
        let after = velocities(&plant);
        let w = plant.last_step_friction_work_j();
        if before
            .iter()
            .zip(&after)
            .any(|((v0, stuck0), (v1, stuck1))| !stuck0 && !stuck1 && v0 * v1 < 0.0)
        {
            b.reversals += 1;
            b.worst_reversal_step_work_j = b.worst_reversal_step_work_j.max(w);
        }
        if w > b.worst_step_work_j {
            b.worst_step_work_j = w;
            b.worst_at_s = t;
        }
        before = after;
    }
    b.total_work_j = plant.friction_work_j();
    b
}

#[test]
fn friction_never_does_positive_work_over_a_step_not_even_across_a_velocity_reversal() {
    for (mechanics, load, amplitude_v, frequency_hz) in [
        (Mechanics::Rigid, LoadCondition::Free, 1.0, 7.0),
        (Mechanics::Rigid, LoadCondition::Free, 3.0, 23.0),
        (Mechanics::Seha, LoadCondition::Free, 2.0, 11.0),
    ] {
        let b = balance(mechanics, load, amplitude_v, frequency_hz);
        println!(
            "{mechanics:?}/{load:?}, {amplitude_v} V at {frequency_hz} Hz: {} sliding reversals (worst of their steps {:.3e} J), worst step friction work {:.3e} J at t = {:.4} s, total {:.4} J",
            b.reversals, b.worst_reversal_step_work_j, b.worst_step_work_j, b.worst_at_s, b.total_work_j
        );
        assert!(
            b.reversals >= 5,
            "the run must reverse while sliding: {}",
            b.reversals
        );
        assert!(b.total_work_j < 0.0, "{}", b.total_work_j);
        assert!(
            b.worst_reversal_step_work_j <= 0.0,
            "{mechanics:?}: friction injected {:.3e} J in a reversal step",
            b.worst_reversal_step_work_j
        );
        assert!(
            b.worst_step_work_j <= 0.0,
            "{mechanics:?}: friction injected {:.3e} J in the step at t = {:.4} s",
            b.worst_step_work_j,
            b.worst_at_s
        );
    }
}
