//! `summary.json`: `git`, `params`, `experiments` (the metrics of each run in the shape of
//! `limbact_experiments::ExperimentResult`), `paper` (the numbers of the paper's section IV and its
//! requirements) and `aggregates` (paper-style mean ± sd over the step amplitudes per controller,
//! and the torque loops' amplitude spread). Keys are sorted, so equal runs give equal files.

use limbact_experiments::metrics::amplitude_spread_db;
use limbact_experiments::{ExperimentResult, LoopKind, ResultMetrics};
use serde_json::{json, Map, Value};

/// Mean and sample standard deviation (n − 1; 0 for a single value), or `None` for no values.
pub fn mean_sd(values: &[f64]) -> Option<(f64, f64)> {
    if values.is_empty() {
        return None;
    }
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let sd = if values.len() > 1 {
        (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    } else {
        0.0
    };
    Some((mean, sd))
}

fn stat(values: &[f64]) -> Value {
    match mean_sd(values) {
        Some((mean, sd)) => json!({"mean": mean, "sd": sd, "n": values.len()}),
        None => json!({"mean": null, "sd": null, "n": 0}),
    }
}

/// The paper's reported results and requirements (`shared/design/experiments.md`), in SI units.
pub fn paper() -> Value {
    json!({
        "source": "Table of section IV of the paper (mean ± sd over the step amplitudes); requirements of section III",
        "position_steps": {
            "SEHA": {"rise_time_s": {"mean": 0.163, "sd": 0.117}, "overshoot_ratio": {"mean": 1.19, "sd": 0.17}},
            "MB": {"rise_time_s": {"mean": 0.081, "sd": 0.013}, "overshoot_ratio": {"mean": 1.11, "sd": 0.10}}
        },
        "requirements": {
            "torque_tracking": {"amplitude_nm": 50.0, "up_to_frequency_hz": 5.0},
            "position_step": {"step_rad": 0.05, "rise_time_max_s": 0.020},
            "delivered_torque_resolution_nm": 1.0,
            "measured_torque_resolution_nm": 0.1
        },
        "findings": [
            "SEHA-PI torque tracking degrades with amplitude (5 -> 15 -> 50 N·m) while MB tracking does not",
            "both position loops show friction-induced static error and saturate at large steps",
            "SEHA position control oscillates (soft spring)",
            "neither meets the 20 ms rise-time requirement"
        ]
    })
}

/// Per controller tag: step statistics over the amplitudes; per torque controller: RMS error per
/// amplitude and the gain spread across amplitudes at each Bode frequency.
pub fn aggregates(results: &[ExperimentResult]) -> Value {
    let mut out = Map::new();
    let mut tags: Vec<String> = Vec::new();
    for r in results {
        let t = r.controller.tag().to_string();
        if !tags.contains(&t) {
            tags.push(t);
        }
    }
    for tag in tags {
        let mine: Vec<&ExperimentResult> = results
            .iter()
            .filter(|r| r.controller.tag() == tag)
            .collect();
        let mut entry = Map::new();
        let steps: Vec<_> = mine
            .iter()
            .filter_map(|r| match (&r.loop_kind, &r.metrics) {
                (LoopKind::Position, ResultMetrics::Position(m)) => Some((r.amplitude, *m)),
                _ => None,
            })
            .collect();
        if !steps.is_empty() {
            let rise: Vec<f64> = steps.iter().filter_map(|(_, m)| m.rise_time_s).collect();
            let over: Vec<f64> = steps.iter().map(|(_, m)| m.overshoot_ratio).collect();
            let settle: Vec<f64> = steps
                .iter()
                .filter_map(|(_, m)| m.settling_time_s)
                .collect();
            let relative_sse: Vec<f64> = steps
                .iter()
                .map(|(a, m)| m.steady_state_error / a.abs())
                .collect();
            entry.insert(
                "position_steps".into(),
                json!({
                    "step_amplitudes_rad": steps.iter().map(|s| s.0).collect::<Vec<_>>(),
                    "rise_time_s": stat(&rise),
                    "steps_without_rise": steps.len() - rise.len(),
                    "overshoot_ratio": stat(&over),
                    "settling_time_s": stat(&settle),
                    "relative_steady_state_error": stat(&relative_sse)
                }),
            );
        }
        let chirps: Vec<_> = mine
            .iter()
            .filter_map(|r| match &r.metrics {
                ResultMetrics::Torque { rms_error, bode } => {
                    Some((r.amplitude, *rms_error, bode.clone()))
                }
                _ => None,
            })
            .collect();
        if !chirps.is_empty() {
            let mut freqs: Vec<f64> = chirps
                .iter()
                .flat_map(|c| c.2.iter().map(|b| b.freq_hz))
                .collect();
            freqs.sort_by(f64::total_cmp);
            freqs.dedup();
            let spread: Vec<Value> = freqs
                .iter()
                .map(|f| {
                    let gains: Vec<f64> = chirps
                        .iter()
                        .filter_map(|c| c.2.iter().find(|b| b.freq_hz == *f).map(|b| b.gain_db))
                        .collect();
                    json!({"freq_hz": f, "gain_spread_db": amplitude_spread_db(&gains)})
                })
                .collect();
            entry.insert(
                "torque_chirps".into(),
                json!({
                    "amplitudes_nm": chirps.iter().map(|c| c.0).collect::<Vec<_>>(),
                    "rms_error_nm": chirps.iter().map(|c| c.1).collect::<Vec<_>>(),
                    "relative_rms_error": chirps.iter().map(|c| c.1 / c.0.abs()).collect::<Vec<_>>(),
                    "gain_spread_db": spread
                }),
            );
        }
        out.insert(tag, Value::Object(entry));
    }
    Value::Object(out)
}

/// The whole file.
pub fn summary(
    git: Value,
    params: Value,
    results: &[ExperimentResult],
) -> Result<Value, crate::RecordingError> {
    let experiments = serde_json::to_value(results).map_err(crate::RecordingError::Summary)?;
    Ok(json!({
        "git": git,
        "params": params,
        "experiments": experiments,
        "paper": paper(),
        "aggregates": aggregates(results),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_and_sample_sd() {
        let (m, s) = mean_sd(&[1.0, 2.0, 3.0]).unwrap();
        assert_eq!(m, 2.0);
        assert!((s - 1.0).abs() < 1e-12);
        assert_eq!(mean_sd(&[4.0]), Some((4.0, 0.0)));
        assert_eq!(mean_sd(&[]), None);
    }

    #[test]
    fn summary_has_the_keys_of_the_issue() {
        let s = summary(json!({"commit": "x"}), json!({}), &[]).unwrap();
        let keys: Vec<&String> = s.as_object().unwrap().keys().collect();
        assert_eq!(
            keys,
            ["aggregates", "experiments", "git", "paper", "params"]
        );
    }
}
