//! Anti-windup across the cascade in the in-process closed loop (decision 0013).

use limbact_control::{PositionMode, TorqueMode};
use limbact_experiments::metrics::step_metrics;
use limbact_experiments::{ClosedLoop, LoopKind, Setup};
use limbact_hydraulics::{LoadCondition, Mechanics};

struct Run {
    inner_saturated_periods: usize,
    peak_i_term_nm: f64,
    overshoot_ratio: f64,
}

fn step(amplitude_rad: f64, antiwindup: bool, torque: TorqueMode, position: PositionMode) -> Run {
    let mut setup = Setup::default();
    setup.plant.mechanics = Mechanics::Rigid;
    setup.plant.load = LoadCondition::Free;
    setup.torque.mode = torque;
    setup.position.mode = position;
    if position == PositionMode::MbCascade {
        // the paper's cascade as decision 0013 measured it (params/position_controller_paper_mb.yaml:
        // p 200, i 500, d 10, no friction compensation). With the issue-23 gains (p 600, d 25,
        // friction compensation) the 1 rad step overshoots 1.0067 without and 1.0038 with the
        // wiring, peak |i term| 6.26 → 4.52 N·m: the same effect on a loop that hardly overshoots
        setup.position.mb_cascade.p = 200.0;
        setup.position.mb_cascade.d = 10.0;
        setup.position.mb_cascade.i = 500.0;
        setup.position.mb_cascade_friction.torque_nm = 0.0;
    }
    let mut cl = ClosedLoop::new(&setup, LoopKind::Position).unwrap();
    cl.cascade_antiwindup = antiwindup;
    let n = 1500;
    let (mut t, mut q) = (Vec::new(), Vec::new());
    let mut sat = 0;
    let mut peak_i: f64 = 0.0;
    // the loop runs the nodes' cores, reference gate included: a reference 1 rad from the measured
    // position cannot arm it, so the first period asks for where the joint is (as the matrix's
    // steps start from 0)
    for k in 0..n {
        let r = if k == 0 { 0.0 } else { amplitude_rad };
        let s = cl.step(r, 0.0).unwrap();
        t.push(k as f64 * cl.period_s());
        q.push(s.truth.q_load_rad);
        sat += s.torque_loop.saturated as usize;
        peak_i = peak_i.max(s.position_loop.unwrap().i_term.abs());
    }
    let m = step_metrics(&t, &q, amplitude_rad, cl.period_s());
    Run {
        inner_saturated_periods: sat,
        peak_i_term_nm: peak_i,
        overshoot_ratio: m.overshoot_ratio,
    }
}

/// A 1 rad step of the paper's cascade (mb_cascade with the paper's gains into the MB torque loop,
/// rigid mechanics, free load) asks for more flow than the valve gives: the MB loop saturates for tens of periods. Without
/// the wiring the position PID (i = 500) integrates behind it and the step overshoots more.
#[test]
fn the_position_integrator_holds_while_the_mb_torque_loop_saturates_and_the_overshoot_drops() {
    let amplitude = 1.0;
    let without = step(amplitude, false, TorqueMode::Mb, PositionMode::MbCascade);
    let with = step(amplitude, true, TorqueMode::Mb, PositionMode::MbCascade);
    for (name, r) in [("without", &without), ("with", &with)] {
        println!(
            "FIGURE 1 rad mb_cascade step, {name} anti-windup across the cascade: MB loop saturated in {} of 1500 periods, peak |i term| {:.3} N·m, overshoot ratio {:.4}",
            r.inner_saturated_periods, r.peak_i_term_nm, r.overshoot_ratio
        );
    }
    // the step does saturate the inner loop, with and without
    assert!(
        without.inner_saturated_periods >= 20,
        "{}",
        without.inner_saturated_periods
    );
    assert!(
        with.inner_saturated_periods >= 20,
        "{}",
        with.inner_saturated_periods
    );
    // windup: the integrator stays well below what it reaches without the wiring
    assert!(
        with.peak_i_term_nm < 0.6 * without.peak_i_term_nm,
        "peak i term {} vs {} N·m",
        with.peak_i_term_nm,
        without.peak_i_term_nm
    );
    // and the overshoot beyond the target shrinks by at least a third
    let (os_with, os_without) = (with.overshoot_ratio - 1.0, without.overshoot_ratio - 1.0);
    assert!(os_without > 0.0, "{os_without}");
    assert!(
        os_with < (2.0 / 3.0) * os_without,
        "overshoot {os_with} vs {os_without}"
    );
}

/// A step that never saturates the inner loop (the matrix's 50 mrad) is untouched by the wiring, bit
/// for bit: the rule only acts behind a saturated torque loop.
#[test]
fn a_step_that_does_not_saturate_the_torque_loop_is_unchanged_by_the_wiring() {
    for (torque, position) in [
        (TorqueMode::Mb, PositionMode::MbCascade),
        (TorqueMode::MbFeedforward, PositionMode::MbTrajectory),
    ] {
        let without = step(0.05, false, torque, position);
        let with = step(0.05, true, torque, position);
        assert_eq!(without.inner_saturated_periods, 0);
        assert_eq!(
            with.overshoot_ratio.to_bits(),
            without.overshoot_ratio.to_bits(),
            "{position:?}"
        );
        assert_eq!(
            with.peak_i_term_nm.to_bits(),
            without.peak_i_term_nm.to_bits()
        );
    }
}
