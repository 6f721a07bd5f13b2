//! The diagnostic measurement on the simulated arm (issue 16): identification within the stated
//! tolerance for every family, transparency of the best family, seeded and repeatable.

use limbact_control::{DiagnosticFamily, DiagnosticGains};
use limbact_experiments::diagnostic::{onsets, run_family, Condition, Protocol};
use limbact_experiments::Setup;

fn relaxed() -> Condition {
    Condition::study(&Setup::default().plant.arm).remove(0)
}

#[test]
fn identification_on_the_simulated_arm_is_within_tolerance_for_every_family() {
    let setup = Setup::default();
    let gains = DiagnosticGains::default();
    let protocol = Protocol {
        repetitions: 3,
        baselines: 2,
        ..Protocol::default()
    };
    for family in DiagnosticFamily::ALL {
        let r = run_family(&setup, &gains, family, &relaxed(), &protocol).unwrap();
        let i = &r.identification;
        println!(
            "{}: J {:+.2} %, B {:+.2} %, K {:+.2} %, τ_d {:+.1} ms, peak {:.1} mrad",
            family.label(),
            100.0 * i.inertia_error,
            100.0 * i.damping_error,
            100.0 * i.stiffness_error,
            1e3 * i.delay_error_s,
            1e3 * i.peak_rad.mean
        );
        assert_eq!(i.repetitions.len(), 3);
        assert!(i.repetitions.iter().all(|r| r.estimate.is_some()));
        // the targets
        assert!(i.stiffness_error.abs() <= 0.10, "{i:?}");
        assert!(i.damping_error.abs() <= 0.10, "{i:?}");
        assert!(i.inertia_error.abs() <= 0.20, "{i:?}");
        assert!(i.delay_error_s.abs() <= 0.005, "{i:?}");
        // the perturbation really happened
        assert!(i.peak_rad.mean > 0.02, "{i:?}");
    }
}

#[test]
fn seha_is_transparent_within_half_a_newton_metre_during_the_reach() {
    let r = run_family(
        &Setup::default(),
        &DiagnosticGains::default(),
        DiagnosticFamily::Seha,
        &relaxed(),
        &Protocol {
            repetitions: 1,
            baselines: 1,
            ..Protocol::default()
        },
    )
    .unwrap();
    println!("SEHA transparent: {:?}", r.transparency);
    assert!(r.transparency.rms_nm <= 0.5);
    // the arm did reach: the exoskeleton followed to within 0.1 rad of the equilibrium
    let last = r.reach.last().unwrap();
    assert!((last.q_rad - 0.5).abs() < 0.05, "{last:?}");
    assert!(r.transparency.lag_rad < 0.1);
}

#[test]
fn onsets_are_seeded_inside_the_window_and_runs_repeat_exactly() {
    let arm = Setup::default().plant.arm;
    let p = Protocol::default();
    let a = onsets(&p, &arm);
    assert_eq!(a, onsets(&p, &arm));
    let switch = arm.reach_start_s + p.switch_after_reach_start_s;
    for t in &a {
        assert!(
            *t >= switch + p.onset_window_s[0] - 1e-9 && *t <= switch + p.onset_window_s[1] + 1e-9
        );
    }
    let b = onsets(
        &Protocol {
            seed: 17,
            ..p.clone()
        },
        &arm,
    );
    assert_ne!(a, b);
    let small = Protocol {
        repetitions: 1,
        baselines: 1,
        ..p
    };
    let run = || {
        run_family(
            &Setup::default(),
            &DiagnosticGains::default(),
            DiagnosticFamily::Mb,
            &relaxed(),
            &small,
        )
        .unwrap()
    };
    let (x, y) = (run(), run());
    assert_eq!(x.identification, y.identification);
    assert_eq!(x.transparency, y.transparency);
}

#[test]
fn a_bad_protocol_is_refused() {
    let p = Protocol {
        amplitude_rad: 1.0,
        ..Protocol::default()
    };
    let e = run_family(
        &Setup::default(),
        &DiagnosticGains::default(),
        DiagnosticFamily::Mb,
        &relaxed(),
        &p,
    )
    .err()
    .unwrap();
    assert!(e.to_string().contains("protocol.amplitude_rad"), "{e}");
}
