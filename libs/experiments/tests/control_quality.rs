//! Issue 23: the control-quality figures of the shipped gains, on the cores the node graph runs
//! (in-process, `limbact_cores` through `run_experiment`). Each figure is asserted against the
//! target it answers and against its measured value (`docs/tuning.md`, real output of
//! `limbact-sim experiment --id all`, `bound`, `sweep`, `diagnostic`) with 10 % of room, so a
//! change that makes one worse by more than 10 % fails here.

use limbact_control::{DiagnosticFamily, DiagnosticGains};
use limbact_experiments::beyond::{gain_change_sweep, LIMIT_CYCLE_P2P_RAD};
use limbact_experiments::bound::bang_bang_bound;
use limbact_experiments::diagnostic::{run_family, Condition, Protocol, Targets};
use limbact_experiments::metrics::StepMetrics;
use limbact_experiments::{run_experiment, ControllerFamily, MatrixConfig, ResultMetrics, Setup};

/// (step mrad, rise ms, overshoot ratio, 5 % settling ms) measured with the shipped gains.
const MB_STEPS: [(f64, f64, f64, f64); 5] = [
    (10.0, 25.0, 1.006, 49.0),
    (25.0, 24.9, 1.004, 48.0),
    (50.0, 25.3, 1.002, 101.0),
    (100.0, 26.9, 1.049, 98.0),
    (200.0, 41.0, 1.032, 110.0),
];
const MBFF_STEPS: [(f64, f64, f64, f64); 5] = [
    (10.0, 12.7, 0.991, 36.0),
    (25.0, 13.3, 1.032, 35.0),
    (50.0, 14.7, 1.024, 61.0),
    (100.0, 23.0, 1.036, 72.0),
    (200.0, 32.4, 1.029, 66.0),
];
/// (step mrad, bang-bang 10–90 % rise ms) measured on the reference plant.
const BOUND: [(f64, f64); 5] = [
    (10.0, 5.6),
    (25.0, 8.1),
    (50.0, 11.0),
    (100.0, 15.8),
    (200.0, 24.0),
];

fn step(id: &str) -> StepMetrics {
    let spec = MatrixConfig::default().find(id).expect("id in the matrix");
    match run_experiment(&spec, &Setup::default(), |_, _| {})
        .expect("runs")
        .result
        .metrics
    {
        ResultMetrics::Position(m) => m,
        _ => panic!("{id} is not a step"),
    }
}

/// The 10 % rule for an overshoot ratio: its excess over 1 (at least 0.01) may grow by 10 %.
fn overshoot_bound(measured: f64) -> f64 {
    1.0 + 1.1 * (measured - 1.0).max(0.01)
}

fn check_steps(tag: &str, table: &[(f64, f64, f64, f64)], max_overshoot: f64) {
    for &(mrad, rise_ms, overshoot, settling_ms) in table {
        let id = format!("P-{tag}-{mrad}");
        let m = step(&id);
        let rise = m.rise_time_s.unwrap_or_else(|| panic!("{id} never rises")) * 1e3;
        assert!(
            rise <= 1.1 * rise_ms,
            "{id}: rise {rise:.1} ms, measured {rise_ms} ms"
        );
        assert!(
            m.overshoot_ratio <= max_overshoot.min(overshoot_bound(overshoot)),
            "{id}: overshoot {:.3}, measured {overshoot}, target {max_overshoot}",
            m.overshoot_ratio
        );
        let settling = m
            .settling_time_s
            .unwrap_or_else(|| panic!("{id} never settles"))
            * 1e3;
        assert!(
            settling <= 1.1 * settling_ms,
            "{id}: settling {settling:.0} ms, measured {settling_ms} ms"
        );
    }
}

#[test]
fn mb_steps_stay_in_the_papers_band_at_every_amplitude() {
    // the paper's MB row: rise 81 ± 13 ms, overshoot 1.11 ± 0.10; the band: rise ≤ 100 ms,
    // overshoot ≤ 1.15 at every step size
    for (_, rise_ms, _, _) in MB_STEPS {
        assert!(rise_ms <= 100.0);
    }
    check_steps("MB", &MB_STEPS, 1.15);
}

#[test]
fn the_papers_mb_gains_still_run_as_they_did() {
    // params/position_controller_paper_mb.yaml: p 200, i 500, d 10, no friction compensation; the
    // 10 mrad step then waits for the integrator (590 ms before issue 23)
    let files: Vec<_> = [
        "plant_sim.yaml",
        "torque_controller.yaml",
        "position_controller.yaml",
        "position_controller_paper_mb.yaml",
    ]
    .iter()
    .map(|f| {
        limbact_params::ParamsFile::load(format!("{}/../../params/{f}", env!("CARGO_MANIFEST_DIR")))
            .unwrap()
    })
    .collect();
    let setup = Setup::load(&files).unwrap();
    assert_eq!(setup.position.mb_cascade.p, 200.0);
    assert_eq!(setup.position.mb_cascade_friction.torque_nm, 0.0);
    // the file and the report's in-process paper row are the same set
    assert_eq!(
        setup.position,
        Setup::default().position.with_paper_mb_cascade()
    );
    let spec = MatrixConfig::default().find("P-MB-10").unwrap();
    let ResultMetrics::Position(m) = run_experiment(&spec, &setup, |_, _| {})
        .unwrap()
        .result
        .metrics
    else {
        panic!("a step")
    };
    let rise = m.rise_time_s.unwrap();
    assert!((rise - 0.5902).abs() < 1e-4, "rise {rise}");
}

#[test]
fn mbff_rises_within_15_ms_up_to_50_mrad_and_keeps_its_figures() {
    check_steps("MBFF", &MBFF_STEPS, 1.05);
    for (mrad, rise_ms, _, _) in MBFF_STEPS {
        if mrad <= 50.0 {
            assert!(rise_ms <= 15.0, "{mrad} mrad: {rise_ms} ms");
        }
    }
}

#[test]
fn the_bang_bang_bound_is_what_the_plant_allows_and_no_loop_beats_it() {
    let plant = Setup::default().plant;
    for ((mrad, bound_ms), (_, mbff_ms, _, _)) in BOUND.iter().zip(MBFF_STEPS) {
        let b = bang_bang_bound(&plant, mrad * 1e-3).unwrap();
        let rise = b.rise_time_s.unwrap() * 1e3;
        assert!(
            (rise - bound_ms).abs() <= 0.1 * bound_ms,
            "{mrad} mrad: bound {rise:.1} ms, measured {bound_ms} ms"
        );
        assert!(b.peak_ratio <= 1.0 && b.peak_ratio > 0.97, "{b:?}");
        // a closed loop that lands without overshoot cannot rise faster than bang-bang
        assert!(
            mbff_ms >= rise,
            "{mrad} mrad: MBFF {mbff_ms} ms < bound {rise:.1} ms"
        );
    }
    // 15 ms at 100 mrad is below the bound: the aim there is not physically reachable
    assert!(BOUND[3].1 > 15.0);
}

#[test]
fn mbff_torque_chirps_keep_the_5_hz_target() {
    for a in [5.0, 15.0, 50.0] {
        let spec = MatrixConfig::default()
            .find(&format!("T-MBFF-{a}"))
            .unwrap();
        let r = run_experiment(&spec, &Setup::default(), |_, _| {})
            .unwrap()
            .result;
        let ResultMetrics::Torque { bode, .. } = r.metrics else {
            panic!("a chirp")
        };
        let p5 = bode
            .iter()
            .find(|b| (b.freq_hz - 5.0).abs() < 1e-9)
            .unwrap();
        assert!(
            p5.gain_db.abs() <= 1.0 && p5.phase_deg >= -30.0,
            "{a} N·m: {p5:?}"
        );
        if a == 50.0 {
            // measured +0.18 dB / −2.5°
            assert!(p5.gain_db.abs() <= 1.1 * 0.18 + 0.005, "{p5:?}");
            assert!(p5.phase_deg >= -1.1 * 2.5 - 0.05, "{p5:?}");
        }
    }
}

#[test]
fn the_gain_changes_are_stable_on_every_plant_of_the_sweep() {
    let rows = gain_change_sweep(&Setup::default(), &MatrixConfig::default()).unwrap();
    assert_eq!(rows.len(), 15);
    for r in &rows {
        let f = &r.figures;
        match f.family {
            ControllerFamily::Mb | ControllerFamily::Mbff => {
                assert!(r.stable(), "{} {:?} is not stable", r.variation, f.family);
                for c in &f.chirps {
                    assert!(
                        c.at_5_hz.gain_db.abs() < 2.0,
                        "{} {:?}: {c:?}",
                        r.variation,
                        f.family
                    );
                }
            }
            // the paper's SEHA PI (gains unchanged by issue 23): stable on every plant; at 200 mrad
            // with the supply 20 % up its 1.5 s record ends in a decaying oscillation, so the
            // long-hold run is made and shows no cycle (docs/tuning.md)
            ControllerFamily::Seha => {
                assert!(r.stable(), "{} SEHA is not stable", r.variation);
                let rejudged: Vec<_> = f
                    .steps
                    .iter()
                    .filter_map(|s| s.long_hold_tail.map(|t| (s.amplitude_rad, s, t)))
                    .collect();
                if r.variation == "P_S +20%" {
                    assert!(
                        rejudged.iter().any(|(a, s, t)| *a == 0.2
                            && s.tail_peak_to_peak_rad >= LIMIT_CYCLE_P2P_RAD
                            && s.tail_reversals >= 2
                            && !t.looks_like_a_cycle()),
                        "P_S +20% SEHA 200 mrad: {rejudged:?}"
                    );
                }
            }
        }
    }
}

#[test]
fn transparency_on_the_co_contracted_arm_is_within_half_a_newton_metre() {
    let setup = Setup::default();
    let stiff = Condition::study(&setup.plant.arm)
        .into_iter()
        .find(|c| c.id == "COCONTRACTED")
        .unwrap();
    // (family, measured RMS N·m)
    for (family, measured) in [
        (DiagnosticFamily::Mb, 0.142),
        (DiagnosticFamily::Mbff, 0.286),
    ] {
        let r = run_family(
            &setup,
            &DiagnosticGains::default(),
            family,
            &stiff,
            &Protocol::default(),
        )
        .unwrap();
        let rms = r.transparency.rms_nm;
        assert!(
            rms <= Targets::TRANSPARENT_RMS_NM && rms <= 1.1 * measured,
            "{family:?}: {rms:.3} N·m, measured {measured}"
        );
        let met = r.targets_met();
        assert!(
            met.transparent_rms && met.stiffness_and_damping && met.inertia && met.delay,
            "{family:?}: {met:?}"
        );
    }
}
