//! Issue 7: the controller beyond the paper (MBFF column) meets the paper's requirements on the
//! reference plant, offline and in lockstep, with the gains of `params/` (tuned once). The paper's
//! two controllers are run on the same plant for comparison. See `docs/beyond-the-paper.md`.

use limbact_experiments::beyond::{family_figures, resolution_error_nm, FamilyFigures};
use limbact_experiments::{ControllerFamily, MatrixConfig, Setup};
use std::sync::OnceLock;

fn mbff() -> &'static FamilyFigures {
    static F: OnceLock<FamilyFigures> = OnceLock::new();
    F.get_or_init(|| {
        family_figures(
            &Setup::default(),
            ControllerFamily::Mbff,
            &MatrixConfig::default(),
        )
        .expect("MBFF column runs")
    })
}

#[test]
fn position_50_mrad_step_meets_every_target() {
    let s = mbff().step(0.050).expect("50 mrad step");
    let m = &s.metrics;
    let rise = m.rise_time_s.expect("rises");
    assert!(rise <= 0.020, "rise {rise} s > 20 ms");
    assert!(m.overshoot_ratio <= 1.05, "overshoot {}", m.overshoot_ratio);
    let settle = m.settling_time_s.expect("settles");
    assert!(settle <= 0.100, "5 % settling {settle} s > 100 ms");
    assert!(
        m.steady_state_error <= 0.5e-3,
        "steady-state error {} rad",
        m.steady_state_error
    );
}

#[test]
fn every_step_size_settles_without_overshoot_or_limit_cycle() {
    let f = mbff();
    assert_eq!(f.steps.len(), 5);
    for s in &f.steps {
        let m = &s.metrics;
        assert!(
            m.overshoot_ratio <= 1.05,
            "{} rad: overshoot {}",
            s.amplitude_rad,
            m.overshoot_ratio
        );
        let settle = m
            .settling_time_s
            .unwrap_or_else(|| panic!("{} rad never settles", s.amplitude_rad));
        assert!(
            settle <= 0.100,
            "{} rad: settling {settle}",
            s.amplitude_rad
        );
        // at rest at the end: less than 4 encoder counts of motion over the last 0.5 s
        assert!(
            s.tail_peak_to_peak_rad < 4.0 * 2.0 * std::f64::consts::PI / 65536.0,
            "{} rad: limit cycle, {} rad peak to peak",
            s.amplitude_rad,
            s.tail_peak_to_peak_rad
        );
        // larger steps take longer: the trajectory respects the actuator's torque (see the doc)
        let rise = m.rise_time_s.expect("rises");
        assert!(rise <= 0.040, "{} rad: rise {rise}", s.amplitude_rad);
    }
}

#[test]
fn the_200_mrad_step_is_slower_and_lands_outside_half_a_milliradian() {
    // the honest figures for the largest step (a miss that issue 7 does not require at this size):
    // its rise is longer than 20 ms because the trajectory keeps the acceleration ≤ 280 rad/s²
    // (≈ 29 N·m plus friction; 320 rad/s² overshoots the 100 mrad step, 360 makes it ring; the
    // bang-bang bound at 200 mrad is 24 ms, tests/control_quality.rs), and its steady-state error
    // is a stiction landing (breakaway 3.5 N·m) that the slow integrator does not clear in 1.5 s
    let s = mbff().step(0.200).expect("200 mrad step");
    let rise = s.metrics.rise_time_s.expect("rises");
    assert!(rise > 0.020 && rise < 0.040, "rise {rise}");
    let sse = s.metrics.steady_state_error;
    assert!(sse > 0.5e-3 && sse < 2.0e-3, "steady-state error {sse}");
}

#[test]
fn torque_50_nm_at_5_hz_meets_the_targets_with_a_flat_amplitude_response() {
    let f = mbff();
    let c = f.chirp(50.0).expect("50 N·m chirp");
    assert!(
        c.at_5_hz.gain_db.abs() <= 1.0,
        "gain {} dB",
        c.at_5_hz.gain_db
    );
    assert!(
        c.at_5_hz.phase_deg >= -30.0,
        "phase {}°",
        c.at_5_hz.phase_deg
    );
    for c in &f.chirps {
        assert!(
            c.at_5_hz.gain_db.abs() <= 1.0 && c.at_5_hz.phase_deg >= -30.0,
            "{} N·m: {:?}",
            c.amplitude_nm,
            c.at_5_hz
        );
    }
    assert!(f.spread_5_hz_db <= 1.0, "spread {} dB", f.spread_5_hz_db);
}

#[test]
fn a_half_newton_metre_reference_is_held_within_half_a_newton_metre() {
    let f = mbff();
    assert!(
        f.resolution_max_error_nm <= 0.5,
        "max error {} N·m",
        f.resolution_max_error_nm
    );
}

#[test]
fn the_paper_controllers_on_the_same_plant_miss_what_mbff_meets() {
    let setup = Setup::default();
    let matrix = MatrixConfig::default();
    let mb = family_figures(&setup, ControllerFamily::Mb, &matrix).unwrap();
    let ours = mbff();
    let rise = |f: &FamilyFigures| f.step(0.050).unwrap().metrics.rise_time_s.unwrap();
    // with the friction compensation of issue 23 the MB cascade rises in 25 ms at 50 mrad: still
    // above the paper's 20 ms, which MBFF meets (14.7 ms, ×0.58 of MB's)
    assert!(rise(&mb) > 0.020, "MB rise {}", rise(&mb));
    assert!(rise(ours) <= 0.020 && rise(ours) < 0.65 * rise(&mb));
    let phase = |f: &FamilyFigures| f.chirp(50.0).unwrap().at_5_hz.phase_deg;
    assert!(phase(&mb) < -30.0, "MB phase {}", phase(&mb));
    assert!(phase(ours) > -30.0);
}

#[test]
fn the_resolution_run_is_deterministic() {
    let s = Setup::default();
    let a = resolution_error_nm(&s, ControllerFamily::Mbff, 0.5).unwrap();
    let b = resolution_error_nm(&s, ControllerFamily::Mbff, 0.5).unwrap();
    assert_eq!(a.to_bits(), b.to_bits());
}
