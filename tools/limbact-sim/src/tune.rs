//! `limbact-sim tune`: grid search of gains on one experiment, the way the gains in `params/` were
//! found (each controller tuned once, at the largest amplitude, as the paper did).
//!
//! `--set torque.mb.pressure_pi.p=20,40,80 --set torque.mb.pressure_pi.i=0,500` runs every
//! combination and prints them ranked by the RMS tracking error of the judged output (for steps,
//! candidates with an overshoot ratio above `--max-overshoot` or that never settle are ranked last).

#[allow(unused_imports)]
use anyhow::{anyhow, Context};
use limbact_experiments::{run_experiment, ExperimentResult, ExperimentSpec, ResultMetrics, Setup};

/// Sets one dotted field (`torque.mb.pressure_pi.p`) of the setup, through its serde form.
pub fn set_field(setup: &Setup, path: &str, value: f64) -> anyhow::Result<Setup> {
    let mut v = serde_json::to_value(setup)?;
    let mut node = &mut v;
    for part in path.split('.') {
        node = node
            .get_mut(part)
            .ok_or_else(|| anyhow!("--set {path}: no parameter '{part}' here"))?;
    }
    if !node.is_number() {
        return Err(anyhow!("--set {path}: not a numeric parameter"));
    }
    *node = serde_json::json!(value);
    serde_json::from_value(v).with_context(|| format!("--set {path}={value}"))
}

pub struct Axis {
    pub path: String,
    pub values: Vec<f64>,
}

pub fn parse_axis(s: &str) -> anyhow::Result<Axis> {
    let (path, list) = s
        .split_once('=')
        .ok_or_else(|| anyhow!("--set '{s}': expected NAME=V1,V2,…"))?;
    let values = list
        .split(',')
        .map(|x| {
            x.trim()
                .parse::<f64>()
                .map_err(|_| anyhow!("--set '{s}': '{x}' is not a number"))
        })
        .collect::<Result<Vec<_>, _>>()?;
    if values.is_empty() {
        return Err(anyhow!("--set '{s}': no values"));
    }
    Ok(Axis {
        path: path.to_string(),
        values,
    })
}

fn cost(r: &ExperimentResult, rms: f64, max_overshoot: f64) -> f64 {
    match &r.metrics {
        ResultMetrics::Torque { .. } => rms,
        ResultMetrics::Position(m) => {
            if m.overshoot_ratio > max_overshoot || m.settling_time_s.is_none() {
                1.0e6 + rms
            } else {
                rms
            }
        }
    }
}

pub fn run(
    spec: &ExperimentSpec,
    base: &Setup,
    axes: &[Axis],
    max_overshoot: f64,
) -> anyhow::Result<String> {
    let mut combos: Vec<Vec<f64>> = vec![vec![]];
    for a in axes {
        combos = combos
            .into_iter()
            .flat_map(|c| a.values.iter().map(move |v| [c.clone(), vec![*v]].concat()))
            .collect();
    }
    let mut rows = Vec::new();
    for combo in &combos {
        let mut setup = base.clone();
        for (a, v) in axes.iter().zip(combo) {
            setup = set_field(&setup, &a.path, *v)?;
        }
        if let Err(e) = setup
            .torque
            .validate()
            .and_then(|_| setup.position.validate())
        {
            return Err(anyhow!("{combo:?}: {e}"));
        }
        let run = run_experiment(spec, &setup, |_, _| {})?;
        let reference: Vec<f64> = run.samples.iter().map(|s| s.reference).collect();
        let output: Vec<f64> = run
            .samples
            .iter()
            .map(|s| limbact_experiments::judged_output(spec, s))
            .collect();
        let rms = limbact_experiments::metrics::rms_error(&reference, &output);
        rows.push((
            cost(&run.result, rms, max_overshoot),
            combo.clone(),
            run.result,
        ));
    }
    rows.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut s = format!("{} candidates on {}, best first\n", rows.len(), spec.id);
    let names: Vec<&str> = axes.iter().map(|a| a.path.as_str()).collect();
    s.push_str(&format!("{:>12}  {}  metrics\n", "cost", names.join("  ")));
    for (c, combo, r) in rows {
        let vals: Vec<String> = combo.iter().map(|v| format!("{v}")).collect();
        let m = match &r.metrics {
            ResultMetrics::Torque { bode, .. } => bode
                .iter()
                .filter(|p| [1.0, 5.0, 10.0].contains(&p.freq_hz))
                .map(|p| format!("{}Hz {:+.2}dB/{:+.0}°", p.freq_hz, p.gain_db, p.phase_deg))
                .collect::<Vec<_>>()
                .join(" "),
            ResultMetrics::Position(m) => format!(
                "rise {} ms, overshoot {:.3}, settling {} ms, sse {:.3} mrad",
                m.rise_time_s
                    .map_or("-".into(), |v| format!("{:.1}", v * 1e3)),
                m.overshoot_ratio,
                m.settling_time_s
                    .map_or("-".into(), |v| format!("{:.0}", v * 1e3)),
                m.steady_state_error * 1e3
            ),
        };
        s.push_str(&format!("{c:>12.5}  {}  {m}\n", vals.join("  ")));
    }
    Ok(s)
}

/// Every combination of `axes` on several position steps at once (`--id P-MB-10,P-MB-25,…`):
/// a candidate's cost is the number of steps that break a bound (overshoot above `max_overshoot`,
/// no 5 % settling, no 90 % rise or a rise above `max_rise_s`, a limit cycle over the last 0.5 s:
/// 4 encoder counts or more and two reversals, marked `~`) times 10⁶ plus its longest rise in
/// seconds, so the best candidate is the fastest worst step among those that keep every bound.
pub fn run_many(
    specs: &[ExperimentSpec],
    base: &Setup,
    axes: &[Axis],
    max_overshoot: f64,
    max_rise_s: f64,
) -> anyhow::Result<String> {
    let mut combos: Vec<Vec<f64>> = vec![vec![]];
    for a in axes {
        combos = combos
            .into_iter()
            .flat_map(|c| a.values.iter().map(move |v| [c.clone(), vec![*v]].concat()))
            .collect();
    }
    let mut rows = Vec::new();
    for combo in &combos {
        let mut setup = base.clone();
        for (a, v) in axes.iter().zip(combo) {
            setup = set_field(&setup, &a.path, *v)?;
        }
        if let Err(e) = setup
            .torque
            .validate()
            .and_then(|_| setup.position.validate())
        {
            return Err(anyhow!("{combo:?}: {e}"));
        }
        let mut broken = 0u32;
        let mut worst_rise: f64 = 0.0;
        let mut cells = Vec::new();
        for spec in specs {
            let run = run_experiment(spec, &setup, |_, _| {})?;
            let ResultMetrics::Position(m) = run.result.metrics else {
                return Err(anyhow!(
                    "{}: several ids are for position steps only",
                    spec.id
                ));
            };
            let rise = m.rise_time_s.unwrap_or(f64::INFINITY);
            // a limit cycle: 4 encoder counts or more peak to peak over the last 0.5 s
            use limbact_experiments::beyond as b;
            let end = run.samples.last().map_or(0.0, |s| s.time_s);
            let tail: Vec<f64> = run
                .samples
                .iter()
                .filter(|s| s.time_s >= end - b::LIMIT_CYCLE_WINDOW_S)
                .map(|s| s.truth.q_load_rad)
                .collect();
            let (lo, hi) = tail
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), q| {
                    (lo.min(*q), hi.max(*q))
                });
            // the limit-cycle test of the robustness sweep (beyond::SweepRow::stable)
            let cycling = hi - lo >= b::LIMIT_CYCLE_P2P_RAD
                && b::motion_reversals(&tail, b::REVERSAL_TRAVEL_RAD) >= 2;
            if m.overshoot_ratio > max_overshoot
                || m.settling_time_s.is_none()
                || rise > max_rise_s
                || cycling
            {
                broken += 1;
            }
            worst_rise = worst_rise.max(rise.min(10.0));
            cells.push(format!(
                "{}{} {}/{:.3}/{}",
                if cycling { "~" } else { "" },
                spec.id,
                m.rise_time_s
                    .map_or("-".into(), |v| format!("{:.1}", v * 1e3)),
                m.overshoot_ratio,
                m.settling_time_s
                    .map_or("-".into(), |v| format!("{:.0}", v * 1e3)),
            ));
        }
        rows.push((f64::from(broken) * 1.0e6 + worst_rise, combo.clone(), cells));
    }
    rows.sort_by(|a, b| a.0.total_cmp(&b.0));
    let ids: Vec<&str> = specs.iter().map(|s| s.id.as_str()).collect();
    let mut s = format!(
        "{} candidates on {}, best first (per step: rise ms / overshoot / settling ms)\n",
        rows.len(),
        ids.join(",")
    );
    let names: Vec<&str> = axes.iter().map(|a| a.path.as_str()).collect();
    s.push_str(&format!("{:>12}  {}  metrics\n", "cost", names.join("  ")));
    for (c, combo, cells) in rows {
        let vals: Vec<String> = combo.iter().map(|v| format!("{v}")).collect();
        s.push_str(&format!(
            "{c:>12.4}  {}  {}\n",
            vals.join("  "),
            cells.join("  ")
        ));
    }
    Ok(s)
}
