//! Every verdict of `findings()` on known inputs, each threshold from both sides: the 1 dB gain
//! spread and the ×1.1 error growth (finding 1), the 0.5 % static error and the ×0.8 peak speed
//! (finding 2), the 1.05 overshoot ratio (finding 3) and the 20 ms rise time (finding 4).

use limbact_experiments::metrics::{BodePoint, StepMetrics};
use limbact_experiments::{
    ControllerFamily, ExperimentResult, ExperimentSpec, LoopKind, MatrixConfig, ResultMetrics,
};
use limbact_report::{findings, RunTrace};

fn family(tag: &str) -> ControllerFamily {
    match tag {
        "SEHA" => ControllerFamily::Seha,
        "MB" => ControllerFamily::Mb,
        _ => ControllerFamily::Mbff,
    }
}

/// A torque chirp result with a 5 Hz gain and a relative RMS error.
fn chirp(tag: &str, amplitude_nm: f64, relative_rms: f64, gain_db: f64) -> ExperimentResult {
    ExperimentResult {
        id: format!("T-{tag}-{amplitude_nm}"),
        loop_kind: LoopKind::Torque,
        controller: family(tag),
        amplitude: amplitude_nm,
        metrics: ResultMetrics::Torque {
            rms_error: relative_rms * amplitude_nm,
            bode: vec![BodePoint {
                freq_hz: 5.0,
                gain_db,
                phase_deg: -10.0,
            }],
        },
    }
}

fn step_metrics(rise_time_s: f64, overshoot_ratio: f64, steady_state_error: f64) -> StepMetrics {
    StepMetrics {
        rise_time_s: Some(rise_time_s),
        overshoot_ratio,
        settling_time_s: Some(0.1),
        steady_state_error,
    }
}

fn step(tag: &str, amplitude_rad: f64, m: StepMetrics) -> ExperimentResult {
    ExperimentResult {
        id: spec(tag, amplitude_rad).id,
        loop_kind: LoopKind::Position,
        controller: family(tag),
        amplitude: amplitude_rad,
        metrics: ResultMetrics::Position(m),
    }
}

fn spec(tag: &str, amplitude_rad: f64) -> ExperimentSpec {
    let matrix = MatrixConfig {
        step_amplitudes_rad: vec![amplitude_rad],
        ..MatrixConfig::default()
    };
    matrix
        .experiments()
        .into_iter()
        .find(|s| s.loop_kind == LoopKind::Position && s.controller == family(tag))
        .expect("the matrix has a step for every controller")
}

/// A step trace whose output ramps at `speed_rad_s` to the step: its normalised peak speed is
/// speed/amplitude.
fn ramp_trace(tag: &str, amplitude_rad: f64, speed_rad_s: f64) -> RunTrace {
    let time_s: Vec<f64> = (0..400).map(|k| k as f64 * 1e-3).collect();
    RunTrace {
        spec: spec(tag, amplitude_rad),
        reference: vec![amplitude_rad; time_s.len()],
        output: time_s
            .iter()
            .map(|t| (speed_rad_s * t).min(amplitude_rad))
            .collect(),
        time_s,
    }
}

fn verdict(results: &[ExperimentResult], traces: &[RunTrace], finding: usize) -> String {
    let all = findings(results, traces);
    assert_eq!(all.len(), 4);
    let text = &all[finding].1;
    println!("finding {}: {text}", finding + 1);
    text.split(".**").next().unwrap_or("").to_string() + ".**"
}

const REPRODUCED: &str = "**Reproduced.**";

/// Finding 1 with SEHA gain spread, SEHA error growth, MB gain spread, MB error growth.
fn finding_1(seha_spread_db: f64, seha_growth: f64, mb_spread_db: f64, mb_growth: f64) -> String {
    let results = vec![
        chirp("SEHA", 5.0, 0.05, 0.0),
        chirp("SEHA", 50.0, 0.05 * seha_growth, -seha_spread_db),
        chirp("MB", 5.0, 0.02, 0.0),
        chirp("MB", 50.0, 0.02 * mb_growth, -mb_spread_db),
    ];
    verdict(&results, &[], 0)
}

#[test]
fn finding_1_the_1_db_spread_and_the_1_1_growth_decide_both_ways() {
    // SEHA degrades by its gain spread alone (error growth ×1.0)
    assert_eq!(finding_1(1.2, 1.0, 0.5, 0.9), REPRODUCED);
    assert_eq!(finding_1(0.8, 1.0, 0.5, 0.9), "**Not reproduced.**");
    // SEHA degrades by its error growth alone (spread 0.5 dB)
    assert_eq!(finding_1(0.5, 1.2, 0.5, 1.0), REPRODUCED);
    assert_eq!(finding_1(0.5, 1.05, 0.5, 1.0), "**Not reproduced.**");
    // MB must hold: spread ≤ 1 dB …
    assert_eq!(finding_1(2.0, 1.5, 1.0, 1.0), REPRODUCED);
    assert_eq!(finding_1(2.0, 1.5, 1.2, 1.0), "**Not reproduced.**");
    // … and grow less than SEHA
    assert_eq!(finding_1(2.0, 1.5, 0.5, 1.6), "**Not reproduced.**");
    // too few chirps
    assert!(verdict(&[chirp("SEHA", 5.0, 0.05, 0.0)], &[], 0).starts_with("**Not tested"));
}

/// Finding 2 for both controllers alike: static error (fraction of the smallest step) and the
/// largest step's peak speed per rad relative to the 50 mrad step's.
fn finding_2(static_error: f64, speed_ratio: f64) -> String {
    let (small, mid, large) = (0.01, 0.05, 0.2);
    let mid_speed = 5.0; // 100 1/s normalised
    let mut results = Vec::new();
    let mut traces = Vec::new();
    for tag in ["SEHA", "MB"] {
        results.push(step(
            tag,
            small,
            step_metrics(0.03, 1.0, static_error * small),
        ));
        results.push(step(tag, mid, step_metrics(0.03, 1.0, 0.0)));
        results.push(step(tag, large, step_metrics(0.03, 1.0, 0.0)));
        traces.push(ramp_trace(tag, small, mid_speed * small / mid));
        traces.push(ramp_trace(tag, mid, mid_speed));
        traces.push(ramp_trace(
            tag,
            large,
            speed_ratio * mid_speed * large / mid,
        ));
    }
    verdict(&results, &traces, 1)
}

#[test]
fn finding_2_the_0_5_percent_static_error_and_the_0_8_speed_ratio_decide_both_ways() {
    assert_eq!(finding_2(0.006, 0.7), REPRODUCED);
    assert_eq!(finding_2(0.004, 0.7), "**Not (fully) reproduced.**");
    assert_eq!(finding_2(0.006, 0.9), "**Not (fully) reproduced.**");
    assert!(verdict(&[], &[], 1).starts_with("**Not tested"));
}

fn finding_3(seha_overshoot: f64, mb_overshoot: f64) -> String {
    let results = vec![
        step("SEHA", 0.05, step_metrics(0.03, seha_overshoot, 0.0)),
        step("MB", 0.05, step_metrics(0.03, mb_overshoot, 0.0)),
    ];
    verdict(&results, &[], 2)
}

#[test]
fn finding_3_the_1_05_overshoot_decides_both_ways() {
    assert_eq!(finding_3(1.06, 1.0), REPRODUCED);
    assert_eq!(finding_3(1.04, 1.0), "**Not reproduced.**");
    // SEHA must also overshoot more than MB
    assert_eq!(finding_3(1.06, 1.07), "**Not reproduced.**");
}

fn finding_4(seha_rise_s: f64, mb_rise_s: f64, mbff_rise_s: f64) -> String {
    let results = vec![
        step("SEHA", 0.05, step_metrics(seha_rise_s, 1.0, 0.0)),
        step("MB", 0.05, step_metrics(mb_rise_s, 1.0, 0.0)),
        step("MBFF", 0.05, step_metrics(mbff_rise_s, 1.0, 0.0)),
    ];
    verdict(&results, &[], 3)
}

#[test]
fn finding_4_the_20_ms_rise_time_decides_both_ways() {
    // neither of the paper's controllers meets 20 ms; MBFF meeting it does not change the verdict
    assert_eq!(finding_4(0.025, 0.0201, 0.015), REPRODUCED);
    assert_eq!(finding_4(0.025, 0.0199, 0.015), "**Not reproduced.**");
    assert_eq!(finding_4(0.0199, 0.025, 0.030), "**Not reproduced.**");
    // exactly 20 ms meets the requirement (≤)
    assert_eq!(finding_4(0.025, 0.020, 0.015), "**Not reproduced.**");
}
