//! The metrics table printed at the end of `experiment`.

use limbact_experiments::{ExperimentResult, ResultMetrics};

fn opt_ms(v: Option<f64>) -> String {
    v.map_or("-".into(), |s| format!("{:.1}", s * 1e3))
}

pub fn render(results: &[ExperimentResult]) -> String {
    let mut s = String::new();
    let torque: Vec<_> = results
        .iter()
        .filter(|r| matches!(r.metrics, ResultMetrics::Torque { .. }))
        .collect();
    let position: Vec<_> = results
        .iter()
        .filter(|r| matches!(r.metrics, ResultMetrics::Position(_)))
        .collect();
    if !torque.is_empty() {
        s.push_str("torque (chirp 1→10 Hz): gain dB / phase deg at 1, 2, 5, 10 Hz\n");
        s.push_str(&format!(
            "{:<11} {:>9} {:>13} {:>13} {:>13} {:>13}\n",
            "id", "rms N·m", "1 Hz", "2 Hz", "5 Hz", "10 Hz"
        ));
        for r in torque {
            if let ResultMetrics::Torque { rms_error, bode } = &r.metrics {
                let at = |f: f64| {
                    bode.iter()
                        .find(|p| (p.freq_hz - f).abs() < 1e-9)
                        .map_or("-".to_string(), |p| {
                            format!("{:+.2}/{:+.0}", p.gain_db, p.phase_deg)
                        })
                };
                s.push_str(&format!(
                    "{:<11} {:>9.3} {:>13} {:>13} {:>13} {:>13}\n",
                    r.id,
                    rms_error,
                    at(1.0),
                    at(2.0),
                    at(5.0),
                    at(10.0)
                ));
            }
        }
    }
    if !position.is_empty() {
        s.push_str(
            "position (step): 10–90 % rise, overshoot ratio, 5 % settling, steady-state error\n",
        );
        s.push_str(&format!(
            "{:<11} {:>9} {:>10} {:>12} {:>10}\n",
            "id", "rise ms", "overshoot", "settling ms", "sse mrad"
        ));
        for r in position {
            if let ResultMetrics::Position(m) = &r.metrics {
                s.push_str(&format!(
                    "{:<11} {:>9} {:>10.3} {:>12} {:>10.3}\n",
                    r.id,
                    opt_ms(m.rise_time_s),
                    m.overshoot_ratio,
                    opt_ms(m.settling_time_s),
                    m.steady_state_error * 1e3
                ));
            }
        }
    }
    s
}
