//! Evaluations for the controller beyond the paper (`docs/beyond-the-paper.md`), shared by the
//! tests and `limbact-sim robustness | study`: the figures issue 7 judges for one controller
//! family, the torque-resolution run, the plant variations of the robustness study and the
//! re-derivation of the model parameters when the hardware (hose, supply) changes.

use crate::closed_loop::{run_experiment, LoopError, ResultMetrics, Setup};
use crate::matrix::{ControllerFamily, ExperimentSpec, LoopKind, MatrixConfig};
use crate::metrics::{amplitude_spread_db, BodePoint, StepMetrics};
use crate::reference::{Reference, Step};
use serde::{Deserialize, Serialize};

/// How long the resolution run holds its reference, s.
pub const RESOLUTION_RUN_S: f64 = 1.0;
/// The resolution error is judged from this long after the reference step, s.
pub const RESOLUTION_SETTLE_S: f64 = 0.3;
/// Limit cycles are looked for over the last this-long of a step record, s.
pub const LIMIT_CYCLE_WINDOW_S: f64 = 0.5;
/// A step whose record ends in what looks like a cycle is run again with this long a record after
/// the step, and judged on that record's last [`LIMIT_CYCLE_WINDOW_S`]: a limit cycle is still there
/// then, a slow decay or a stick-slip creep towards the reference is not, s.
pub const LONG_HOLD_S: f64 = 6.0;

/// One step of the matrix, with the peak-to-peak motion over the record's last 0.5 s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepFigure {
    pub amplitude_rad: f64,
    #[serde(flatten)]
    pub metrics: StepMetrics,
    /// peak-to-peak q_load over the last 0.5 s (the last third of a shorter record; a limit cycle
    /// shows here), rad
    pub tail_peak_to_peak_rad: f64,
    /// reversals of the motion of q_load over the last 0.5 s, each after a travel of at least
    /// [`REVERSAL_TRAVEL_RAD`] ([`motion_reversals`]): 0 or 1 for a joint that lands or makes one
    /// late correction, 2 or more for a limit cycle
    #[serde(default)]
    pub tail_reversals: usize,
    /// measured only when the record's tail looks like a cycle ([`Tail::looks_like_a_cycle`]): the
    /// same tail figures over the last 0.5 s of a [`LONG_HOLD_S`] record of the same step
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub long_hold_tail: Option<Tail>,
}

/// The motion of q_load over the end of a step record.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Tail {
    /// peak to peak, rad
    pub peak_to_peak_rad: f64,
    /// reversals of the motion ([`motion_reversals`])
    pub reversals: usize,
}

impl Tail {
    /// The tail figures over the last [`LIMIT_CYCLE_WINDOW_S`] (at most `max_window_s`) of `q_load_rad`
    /// sampled at `times_s`.
    pub fn of(times_s: &[f64], q_load_rad: &[f64], max_window_s: f64) -> Self {
        let end = times_s.last().copied().unwrap_or(0.0);
        let window = LIMIT_CYCLE_WINDOW_S.min(max_window_s);
        let tail: Vec<f64> = times_s
            .iter()
            .zip(q_load_rad)
            .filter(|(t, _)| **t >= end - window)
            .map(|(_, q)| *q)
            .collect();
        let hi = tail.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let lo = tail.iter().cloned().fold(f64::INFINITY, f64::min);
        Self {
            peak_to_peak_rad: if tail.is_empty() { 0.0 } else { hi - lo },
            reversals: motion_reversals(&tail, REVERSAL_TRAVEL_RAD),
        }
    }

    /// At least [`LIMIT_CYCLE_P2P_RAD`] peak to peak and two reversals: a cycle, or a decay not
    /// over yet.
    pub fn looks_like_a_cycle(&self) -> bool {
        self.peak_to_peak_rad >= LIMIT_CYCLE_P2P_RAD && self.reversals >= 2
    }
}

impl StepFigure {
    /// The joint is still cycling at the end of the step: the long-hold tail where it was
    /// measured, else the record's own.
    pub fn limit_cycle(&self) -> bool {
        self.long_hold_tail
            .unwrap_or(Tail {
                peak_to_peak_rad: self.tail_peak_to_peak_rad,
                reversals: self.tail_reversals,
            })
            .looks_like_a_cycle()
    }
}

/// Travel that counts as a motion for [`motion_reversals`]: 2 encoder counts of the reference
/// encoder (2¹⁶ per revolution), rad.
pub const REVERSAL_TRAVEL_RAD: f64 = 2.0 * 2.0 * std::f64::consts::PI / 65536.0;

/// How often a signal turns back after moving at least `travel` in one direction (a hysteresis
/// counter: quantisation steps and one-way creep count 0, an oscillation 2 per period).
pub fn motion_reversals(x: &[f64], travel: f64) -> usize {
    let Some(&first) = x.first() else {
        return 0;
    };
    // direction of the current motion (0 until the first travel), and its extreme so far
    let (mut dir, mut extreme, mut anchor, mut count) = (0.0f64, first, first, 0usize);
    for &v in &x[1..] {
        if dir == 0.0 {
            if (v - anchor).abs() >= travel {
                dir = (v - anchor).signum();
                extreme = v;
            }
            continue;
        }
        if (v - extreme) * dir > 0.0 {
            extreme = v;
        } else if (extreme - v) * dir >= travel {
            count += 1;
            dir = -dir;
            extreme = v;
            anchor = v;
        }
    }
    let _ = anchor;
    count
}

/// One chirp of the matrix at 5 Hz.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ChirpFigure {
    pub amplitude_nm: f64,
    pub at_5_hz: BodePoint,
    pub rms_error_nm: f64,
}

/// Everything issue 7 judges, for one controller family on one plant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FamilyFigures {
    pub family: ControllerFamily,
    pub steps: Vec<StepFigure>,
    pub chirps: Vec<ChirpFigure>,
    /// spread of the 5 Hz gain over the chirp amplitudes, dB
    pub spread_5_hz_db: f64,
    /// largest |T_act − T_r| while a 0.5 N·m reference is held (blocked load), N·m
    pub resolution_max_error_nm: f64,
    pub resolution_reference_nm: f64,
}

impl FamilyFigures {
    pub fn step(&self, amplitude_rad: f64) -> Option<&StepFigure> {
        self.steps
            .iter()
            .find(|s| (s.amplitude_rad - amplitude_rad).abs() < 1e-9)
    }
    pub fn chirp(&self, amplitude_nm: f64) -> Option<&ChirpFigure> {
        self.chirps
            .iter()
            .find(|c| (c.amplitude_nm - amplitude_nm).abs() < 1e-9)
    }
    pub fn max_overshoot_ratio(&self) -> f64 {
        self.steps
            .iter()
            .map(|s| s.metrics.overshoot_ratio)
            .fold(0.0, f64::max)
    }
}

/// The spec of the resolution run: a torque "step" to `reference_nm`, load blocked.
pub fn resolution_spec(family: ControllerFamily, reference_nm: f64) -> ExperimentSpec {
    ExperimentSpec {
        id: format!("R-{}-{}", family.tag(), reference_nm),
        loop_kind: LoopKind::Torque,
        controller: family,
        amplitude: reference_nm,
        reference: Reference::Step(Step {
            amplitude: reference_nm,
            start_s: 0.05,
        }),
        duration_s: RESOLUTION_RUN_S,
        bode_frequencies_hz: vec![],
        position_mode: MatrixConfig::default().position_mode_for(family),
    }
}

/// Largest |T_out − T_r| from `RESOLUTION_SETTLE_S` after the reference step to the end.
pub fn resolution_error_nm(
    setup: &Setup,
    family: ControllerFamily,
    reference_nm: f64,
) -> Result<f64, LoopError> {
    let spec = resolution_spec(family, reference_nm);
    let run = run_experiment(&spec, setup, |_, _| {})?;
    let from = 0.05 + RESOLUTION_SETTLE_S;
    Ok(run
        .samples
        .iter()
        .filter(|s| s.time_s >= from)
        .map(|s| (crate::closed_loop::judged_output(&spec, s) - reference_nm).abs())
        .fold(0.0, f64::max))
}

fn step_tail(samples: &[crate::closed_loop::Sample], max_window_s: f64) -> Tail {
    let times: Vec<f64> = samples.iter().map(|s| s.time_s).collect();
    let q: Vec<f64> = samples.iter().map(|s| s.truth.q_load_rad).collect();
    Tail::of(&times, &q, max_window_s)
}

/// Runs the matrix column of `family` (every chirp and step of `matrix`) and the resolution run.
pub fn family_figures(
    setup: &Setup,
    family: ControllerFamily,
    matrix: &MatrixConfig,
) -> Result<FamilyFigures, LoopError> {
    let m = MatrixConfig {
        controllers: vec![family],
        ..matrix.clone()
    };
    let mut steps = Vec::new();
    let mut chirps = Vec::new();
    for spec in m.experiments() {
        let run = run_experiment(&spec, setup, |_, _| {})?;
        match &run.result.metrics {
            ResultMetrics::Position(sm) => {
                // the last 0.5 s, or the last third of a shorter step record (the quick matrix's
                // 0.3 s), so the window never reaches back into the rise
                let tail = step_tail(&run.samples, m.step_duration_s / 3.0);
                let long_hold_tail = if tail.looks_like_a_cycle() {
                    let long = ExperimentSpec {
                        duration_s: m.step_start_s + LONG_HOLD_S.max(m.step_duration_s),
                        ..spec.clone()
                    };
                    let run = run_experiment(&long, setup, |_, _| {})?;
                    Some(step_tail(&run.samples, LIMIT_CYCLE_WINDOW_S))
                } else {
                    None
                };
                steps.push(StepFigure {
                    amplitude_rad: spec.amplitude,
                    metrics: *sm,
                    tail_peak_to_peak_rad: tail.peak_to_peak_rad,
                    tail_reversals: tail.reversals,
                    long_hold_tail,
                });
            }
            ResultMetrics::Torque { rms_error, bode } => {
                let at_5_hz = bode
                    .iter()
                    .find(|p| (p.freq_hz - 5.0).abs() < 1e-9)
                    .copied()
                    .ok_or_else(|| LoopError::Setup(format!("{}: no 5 Hz point", spec.id)))?;
                chirps.push(ChirpFigure {
                    amplitude_nm: spec.amplitude,
                    at_5_hz,
                    rms_error_nm: *rms_error,
                });
            }
        }
    }
    let gains: Vec<f64> = chirps.iter().map(|c| c.at_5_hz.gain_db).collect();
    let resolution_reference_nm = 0.5;
    Ok(FamilyFigures {
        family,
        spread_5_hz_db: amplitude_spread_db(&gains),
        resolution_max_error_nm: resolution_error_nm(setup, family, resolution_reference_nm)?,
        resolution_reference_nm,
        steps,
        chirps,
    })
}

/// A plant variation of the robustness study: the controllers keep their gains and their own model.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantVariation {
    pub name: String,
    pub setup: Setup,
}

/// Reference plant, β_eff / friction / J_load / P_S at ×0.8 and ×1.2, and sensor noise on. Only
/// the plant changes: the controllers' own model parameters stay at the reference values, so this
/// is model mismatch, as a real machine would give it. One extra case gives the controllers' model
/// the lowered supply pressure (a machine can measure it).
pub fn robustness_variations(base: &Setup) -> Vec<PlantVariation> {
    let mut out = vec![PlantVariation {
        name: "reference".into(),
        setup: base.clone(),
    }];
    for factor in [0.8, 1.2] {
        let tag = if factor < 1.0 { "-20%" } else { "+20%" };
        let mut s = base.clone();
        s.plant.fluid.bulk_modulus_pa *= factor;
        out.push(PlantVariation {
            name: format!("beta_eff {tag}"),
            setup: s,
        });
        let mut s = base.clone();
        for f in [
            &mut s.plant.actuator.friction,
            &mut s.plant.load_body.friction,
        ] {
            f.static_torque_nm *= factor;
            f.coulomb_torque_nm *= factor;
            f.viscous_nm_s_per_rad *= factor;
        }
        out.push(PlantVariation {
            name: format!("friction {tag}"),
            setup: s,
        });
        let mut s = base.clone();
        s.plant.load_body.inertia_kg_m2 *= factor;
        out.push(PlantVariation {
            name: format!("J_load {tag}"),
            setup: s,
        });
        let mut s = base.clone();
        s.plant.supply_pressure_pa *= factor;
        out.push(PlantVariation {
            name: format!("P_S {tag}"),
            setup: s,
        });
    }
    // the one plant value a machine can measure and hand to the controller: the supply pressure
    let mut s = base.clone();
    s.plant.supply_pressure_pa *= 0.8;
    for m in [&mut s.torque.mb.model, &mut s.torque.mb_feedforward.model] {
        m.supply_pressure_pa = s.plant.supply_pressure_pa;
    }
    out.push(PlantVariation {
        name: "P_S -20% (model told)".into(),
        setup: s,
    });
    let mut s = base.clone();
    s.plant.sensors.noise_enabled = true;
    out.push(PlantVariation {
        name: "sensor noise on".into(),
        setup: s,
    });
    out
}

/// Issue 23 item 4, the gain-change sweep: the reference plant, the supply pressure at ×0.8 and
/// ×1.2, the hose length ×1.5 and every friction torque ×1.5 (vane and bearing: T_s, T_c, f_v). Only
/// the plant changes (the controllers keep their gains and their own model), as in
/// [`robustness_variations`].
pub fn gain_change_variations(base: &Setup) -> Vec<PlantVariation> {
    let mut out = vec![PlantVariation {
        name: "reference".into(),
        setup: base.clone(),
    }];
    for (name, factor) in [("P_S -20%", 0.8), ("P_S +20%", 1.2)] {
        let mut s = base.clone();
        s.plant.supply_pressure_pa *= factor;
        out.push(PlantVariation {
            name: name.into(),
            setup: s,
        });
    }
    let mut s = base.clone();
    s.plant.hose.length_m *= 1.5;
    out.push(PlantVariation {
        name: "hose x1.5".into(),
        setup: s,
    });
    let mut s = base.clone();
    for f in [
        &mut s.plant.actuator.friction,
        &mut s.plant.load_body.friction,
    ] {
        f.static_torque_nm *= 1.5;
        f.coulomb_torque_nm *= 1.5;
        f.viscous_nm_s_per_rad *= 1.5;
    }
    out.push(PlantVariation {
        name: "friction x1.5".into(),
        setup: s,
    });
    out
}

/// Peak-to-peak motion over a step record's last 0.5 s that counts as a limit cycle: 4 encoder
/// counts of the reference encoder (2¹⁶ per revolution), rad.
pub const LIMIT_CYCLE_P2P_RAD: f64 = 4.0 * 2.0 * std::f64::consts::PI / 65536.0;
/// A chirp gain above this at 5 Hz counts as an unstable torque loop, dB.
pub const UNSTABLE_CHIRP_GAIN_DB: f64 = 6.0;

/// One family on one plant variation of [`gain_change_variations`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepRow {
    pub variation: String,
    pub figures: FamilyFigures,
}

impl SweepRow {
    /// No limit cycle at the end of any step (over the last 0.5 s, fewer than 4 encoder counts
    /// peak to peak or fewer than two reversals of the motion: a late one-way landing is not a
    /// cycle) and no chirp gain above +6 dB at 5 Hz: the family is stable on this plant.
    pub fn stable(&self) -> bool {
        self.figures.steps.iter().all(|s| !s.limit_cycle())
            && self.figures.chirps.iter().all(|c| {
                c.at_5_hz.gain_db.is_finite() && c.at_5_hz.gain_db < UNSTABLE_CHIRP_GAIN_DB
            })
    }
}

/// Every family of `matrix` on every variation of [`gain_change_variations`] (the matrix's steps
/// and chirps, plus the resolution run).
pub fn gain_change_sweep(base: &Setup, matrix: &MatrixConfig) -> Result<Vec<SweepRow>, LoopError> {
    let mut rows = Vec::new();
    for v in gain_change_variations(base) {
        for &family in &matrix.controllers {
            rows.push(SweepRow {
                variation: v.name.clone(),
                figures: family_figures(&v.setup, family, matrix)?,
            });
        }
    }
    Ok(rows)
}

/// For a hardware change (hose length or bore, supply pressure): sets the controllers' *model*
/// parameters from the new plant — hose volume and supply pressure of both MB models and the
/// beyond-the-paper loop's K_h = 2·V_r²/C_h — and keeps every gain. τ_d stays at 7 ms: measured, it
/// is the actuator's whole torque-to-motion lag and scaling it with L/c makes short hoses worse
/// (docs/beyond-the-paper.md). A smaller RK4 step is chosen if the shorter hose segments need one.
pub fn adapt_to_hardware(base: &Setup) -> Setup {
    let mut s = base.clone();
    let p = &s.plant;
    let hose_volume = p.hose_volume_m3();
    let supply = p.supply_pressure_pa;
    let lam = p.stiffest_eigenvalue_estimate_per_s();
    let period = s.torque.period_s;
    let h_max = 0.9 * limbact_hydraulics::params::RK4_STABILITY_LIMIT / lam;
    let substeps = (period / h_max.min(s.plant.integration.step_s))
        .ceil()
        .max(1.0);
    s.plant.integration.step_s = period / substeps;
    for m in [&mut s.torque.mb.model, &mut s.torque.mb_feedforward.model] {
        m.hose_volume_m3 = hose_volume;
        m.supply_pressure_pa = supply;
    }
    let t = &mut s.position.mb_trajectory;
    let m = &s.torque.mb_feedforward.model;
    let (va, vb) = m.side_volumes_m3(0.0);
    let compliance = 2.0 * va * vb / (m.bulk_modulus_pa * (va + vb));
    t.displacement_flow_gain_nm_per_rad =
        2.0 * m.displacement_m3_per_rad * m.displacement_m3_per_rad / compliance;
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn adapting_the_reference_hardware_changes_nothing_that_matters() {
        let base = Setup::default();
        let a = adapt_to_hardware(&base);
        assert_eq!(a.plant, base.plant);
        // the hose volume is recomputed (π·d²/4·L): equal to the last bits, then nothing else differs
        let mut t = a.torque.clone();
        for (m, r) in [
            (&mut t.mb.model, &base.torque.mb.model),
            (
                &mut t.mb_feedforward.model,
                &base.torque.mb_feedforward.model,
            ),
        ] {
            assert!((m.hose_volume_m3 / r.hose_volume_m3 - 1.0).abs() < 1e-12);
            m.hose_volume_m3 = r.hose_volume_m3;
        }
        assert_eq!(t, base.torque);
        let (x, y) = (&a.position.mb_trajectory, &base.position.mb_trajectory);
        assert!((x.feedback_delay_s - y.feedback_delay_s).abs() < 1e-12);
        // K_h of the reference model is the 664 N·m/rad of the defaults (rounded)
        assert!((x.displacement_flow_gain_nm_per_rad - 664.0).abs() < 1.0);
    }

    #[test]
    fn reversals_count_an_oscillation_and_not_a_landing() {
        let t = REVERSAL_TRAVEL_RAD;
        // a one-way late correction with quantisation flicker
        let landing = [0.0, 0.1 * t, 0.0, 3.0 * t, 6.0 * t, 5.9 * t, 6.0 * t];
        assert_eq!(motion_reversals(&landing, t), 0);
        // two periods of an oscillation of ±1.5 travel
        let cycle: Vec<f64> = (0..200).map(|k| 1.5 * t * (k as f64 * 0.1).sin()).collect();
        assert!(
            motion_reversals(&cycle, t) >= 4,
            "{}",
            motion_reversals(&cycle, t)
        );
        assert_eq!(motion_reversals(&[], t), 0);
    }

    #[test]
    fn a_tail_is_judged_over_its_last_half_second_and_a_long_hold_overrides_it() {
        let times: Vec<f64> = (0..=2000).map(|k| k as f64 * 1e-3).collect();
        // 10 Hz at ±3 encoder counts in the last 0.5 s only
        let swing = 3.0 * REVERSAL_TRAVEL_RAD;
        let q: Vec<f64> = times
            .iter()
            .map(|t| {
                if *t >= 1.5 {
                    swing * (2.0 * std::f64::consts::PI * 10.0 * t).sin()
                } else {
                    0.0
                }
            })
            .collect();
        let tail = Tail::of(&times, &q, 1.0);
        assert!(tail.looks_like_a_cycle(), "{tail:?}");
        // a short window (the quick matrix: a third of its record) sees less of it
        assert!(Tail::of(&times, &q, 0.05).reversals <= tail.reversals);
        let still = Tail::of(&times, &vec![0.1; times.len()], 1.0);
        assert!(!still.looks_like_a_cycle());
        let mut step = StepFigure {
            amplitude_rad: 0.2,
            metrics: StepMetrics {
                rise_time_s: Some(0.2),
                overshoot_ratio: 1.1,
                settling_time_s: Some(1.0),
                steady_state_error: 0.0,
            },
            tail_peak_to_peak_rad: tail.peak_to_peak_rad,
            tail_reversals: tail.reversals,
            long_hold_tail: None,
        };
        assert!(step.limit_cycle());
        step.long_hold_tail = Some(still);
        assert!(
            !step.limit_cycle(),
            "a swing that is over in the long hold is no cycle"
        );
        step.long_hold_tail = Some(tail);
        assert!(step.limit_cycle());
    }

    #[test]
    fn the_gain_change_variations_change_only_the_plant() {
        let base = Setup::default();
        let v = gain_change_variations(&base);
        let names: Vec<&str> = v.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "reference",
                "P_S -20%",
                "P_S +20%",
                "hose x1.5",
                "friction x1.5"
            ]
        );
        for c in &v {
            assert_eq!(c.setup.torque, base.torque, "{}", c.name);
            assert_eq!(c.setup.position, base.position, "{}", c.name);
        }
        assert!((v[3].setup.plant.hose.length_m / base.plant.hose.length_m - 1.5).abs() < 1e-12);
        let f = &v[4].setup.plant.actuator.friction;
        assert!(
            (f.static_torque_nm / base.plant.actuator.friction.static_torque_nm - 1.5).abs()
                < 1e-12
        );
    }

    #[test]
    fn the_variations_change_only_the_plant() {
        let base = Setup::default();
        let v = robustness_variations(&base);
        assert_eq!(v.len(), 11);
        for c in v.iter().filter(|c| !c.name.contains("model told")) {
            assert_eq!(c.setup.torque, base.torque, "{}", c.name);
            assert_eq!(c.setup.position, base.position, "{}", c.name);
        }
    }
}
