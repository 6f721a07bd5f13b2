//! The diagnostic measurement of issue 16, in-process: the arm (`load: arm`) reaches while the
//! exoskeleton is transparent; then, in other trials, the controller switches to position control
//! during the reach and applies a ramp-and-hold perturbation at a seeded random time; the impedance
//! is identified from the recorded interaction torque and angle ([`crate::identify`]).
//! Method and results: `docs/diagnostic-measurement.md`.

use crate::closed_loop::{feedback_from, LoopError, Setup};
use crate::identify::{identify, IdentificationSettings, ImpedanceEstimate};
use limbact_control::diagnostic::{DiagnosticCommand, DiagnosticController, DiagnosticFamily};
use limbact_control::{DiagnosticGains, TrajectoryPoint};
use limbact_hydraulics::arm::minimum_jerk;
use limbact_hydraulics::sensors::SplitMix64;
use limbact_hydraulics::{ArmParams, LoadCondition, Mechanics, Plant, PlantParams};
use serde::{Deserialize, Serialize};

/// The protocol (timing of the trials, the perturbation, the repetitions).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Protocol {
    /// length of every trial, s
    pub trial_s: f64,
    /// position control starts this long after the reach starts, s
    pub switch_after_reach_start_s: f64,
    /// the perturbation starts at a seeded uniform time in this window after the switch, s
    pub onset_window_s: [f64; 2],
    /// ramp-and-hold: amplitude, duration of the minimum-jerk ramp (its 10–90 % rise is half of it),
    /// hold time; then back by the same ramp
    pub amplitude_rad: f64,
    pub ramp_s: f64,
    pub hold_s: f64,
    pub repetitions: usize,
    /// unperturbed trials averaged into the baseline
    pub baselines: usize,
    pub seed: u64,
    /// the identification window: from this long before the onset to this long after
    pub window_before_s: f64,
    pub window_after_s: f64,
    pub identification: IdentificationSettings,
}

impl Default for Protocol {
    fn default() -> Self {
        Self {
            trial_s: 1.3,
            switch_after_reach_start_s: 0.1,
            onset_window_s: [0.05, 0.25],
            amplitude_rad: 0.03,
            ramp_s: 0.035,
            hold_s: 0.25,
            repetitions: 6,
            baselines: 4,
            seed: 16,
            window_before_s: 0.05,
            window_after_s: 0.45,
            identification: IdentificationSettings::default(),
        }
    }
}

/// A `protocol.*` setting of the diagnostic measurement that is refused; names the setting.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProtocolError {
    #[error("protocol.{name} must be finite and > 0, got {value}")]
    NotPositive { name: &'static str, value: f64 },
    #[error("protocol.amplitude_rad must be within ±0.2 rad, got {0}")]
    Amplitude(f64),
    #[error("protocol.onset_window_s must be 0 ≤ a ≤ b, got [{0}, {1}]")]
    OnsetWindow(f64, f64),
    #[error("protocol.repetitions and protocol.baselines must be ≥ 1")]
    Counts,
}

impl Protocol {
    pub fn validate(&self) -> Result<(), ProtocolError> {
        let pos = |name: &'static str, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(ProtocolError::NotPositive { name, value })
            }
        };
        pos("trial_s", self.trial_s)?;
        pos(
            "switch_after_reach_start_s",
            self.switch_after_reach_start_s,
        )?;
        pos("ramp_s", self.ramp_s)?;
        pos("hold_s", self.hold_s)?;
        pos("window_before_s", self.window_before_s)?;
        pos("window_after_s", self.window_after_s)?;
        if !(self.amplitude_rad.is_finite() && self.amplitude_rad.abs() <= 0.2) {
            return Err(ProtocolError::Amplitude(self.amplitude_rad));
        }
        let [a, b] = self.onset_window_s;
        if !(a.is_finite() && b.is_finite() && 0.0 <= a && a <= b) {
            return Err(ProtocolError::OnsetWindow(a, b));
        }
        if self.repetitions == 0 || self.baselines == 0 {
            return Err(ProtocolError::Counts);
        }
        Ok(())
    }

    /// The perturbation p(t) (position, velocity, acceleration) `t` after its onset.
    pub fn perturbation(&self, t: f64) -> TrajectoryPoint {
        let back = self.ramp_s + self.hold_s;
        let f = |t: f64| {
            let (q1, v1, a1) = mj_full(t, self.ramp_s, self.amplitude_rad);
            let (q2, v2, a2) = mj_full(t - back, self.ramp_s, self.amplitude_rad);
            (q1 - q2, v1 - v2, a1 - a2)
        };
        let (q, v, a) = f(t);
        TrajectoryPoint {
            position_rad: q,
            velocity_rad_s: v,
            acceleration_rad_s2: a,
            jerk_rad_s3: 0.0,
        }
    }
}

/// Minimum-jerk position, velocity and acceleration.
fn mj_full(t: f64, duration: f64, amplitude: f64) -> (f64, f64, f64) {
    let (q, v) = minimum_jerk(t, duration, amplitude);
    let a = if t <= 0.0 || t >= duration {
        0.0
    } else {
        let s = t / duration;
        amplitude / (duration * duration) * 60.0 * s * (1.0 - 3.0 * s + 2.0 * s * s)
    };
    (q, v, a)
}

/// A condition of the study: the arm and the sensor as the plant simulates them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Condition {
    /// short upper-case tag for experiment ids (`D-<ID>-<FAMILY>`, e.g. `D-RELAXED-MB`)
    pub id: String,
    pub name: String,
    pub arm: ArmParams,
}

impl Condition {
    /// nominal (relaxed arm), co-contracted (stiffness ×4), doubled sensor noise
    pub fn study(arm: &ArmParams) -> Vec<Condition> {
        let mut stiff = arm.clone();
        stiff.stiffness_nm_per_rad *= 4.0;
        let mut noisy = arm.clone();
        noisy.torque_sensor_noise_sd_nm *= 2.0;
        vec![
            Condition {
                id: "RELAXED".into(),
                name: "relaxed".into(),
                arm: arm.clone(),
            },
            Condition {
                id: "COCONTRACTED".into(),
                name: "co-contracted (K ×4)".into(),
                arm: stiff,
            },
            Condition {
                id: "NOISE2".into(),
                name: "sensor noise ×2".into(),
                arm: noisy,
            },
        ]
    }
}

/// One period of a trial.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TrialSample {
    pub t_s: f64,
    /// encoder q_load and the interaction-torque sensor (what the identification sees)
    pub q_measured_rad: f64,
    pub torque_interaction_measured_nm: f64,
    /// true values
    pub q_rad: f64,
    pub torque_interaction_nm: f64,
    pub equilibrium_rad: f64,
    pub q_reference_rad: f64,
    pub tracking: bool,
    pub torque_reference_nm: f64,
    pub u_v: f64,
}

/// Plant parameters of the diagnostic setup of one family: the family's mechanics, `load: arm`.
pub fn plant_for(family: DiagnosticFamily, plant: &PlantParams, arm: &ArmParams) -> PlantParams {
    let mut p = plant.clone();
    p.mechanics = match family {
        DiagnosticFamily::Seha => Mechanics::Seha,
        DiagnosticFamily::Mb | DiagnosticFamily::Mbff => Mechanics::Rigid,
    };
    p.load = LoadCondition::Arm;
    p.arm = arm.clone();
    p
}

/// What a trial does after the switch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TrialKind {
    Transparent,
    Baseline,
    Perturbed { onset_s: f64 },
}

/// One trial of a family's measurement: what it does and the seed of its interaction-torque sensor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrialPlan {
    pub kind: TrialKind,
    pub sensor_seed: u64,
}

/// The trials of one family under one condition, in the order they run: the transparent reach,
/// the baselines, the perturbed repetitions (seeded onsets).
pub fn trial_plans(protocol: &Protocol, arm: &ArmParams) -> Vec<TrialPlan> {
    let seed0 = arm.torque_sensor_seed;
    let mut plans = vec![TrialPlan {
        kind: TrialKind::Transparent,
        sensor_seed: seed0,
    }];
    plans.extend((0..protocol.baselines).map(|b| TrialPlan {
        kind: TrialKind::Baseline,
        sensor_seed: seed0 + 1 + b as u64,
    }));
    plans.extend(
        onsets(protocol, arm)
            .into_iter()
            .enumerate()
            .map(|(r, onset_s)| TrialPlan {
                kind: TrialKind::Perturbed { onset_s },
                sensor_seed: seed0 + 1000 + r as u64,
            }),
    );
    plans
}

/// Number of controller periods of one trial.
pub fn trial_periods(protocol: &Protocol, period_s: f64) -> usize {
    (protocol.trial_s / period_s).round() as usize
}

/// The outer law's command of each period of one trial: transparent until the switch, then the
/// reach template (offset to where the load is at the switch) plus the perturbation, with the point
/// τ_lead ahead for the feed-forward. The in-process study and the scenario on the node graph both
/// command through this.
#[derive(Debug, Clone)]
pub struct TrialCommands {
    arm: ArmParams,
    protocol: Protocol,
    kind: TrialKind,
    lead_s: f64,
    switch_s: f64,
    offset: Option<f64>,
}

/// One period's command and what is recorded of it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrialCommand {
    pub command: DiagnosticCommand,
    /// the position reference (NaN while transparent)
    pub q_reference_rad: f64,
    pub tracking: bool,
}

impl TrialCommands {
    pub fn new(arm: &ArmParams, protocol: &Protocol, kind: TrialKind, lead_s: f64) -> Self {
        Self {
            arm: arm.clone(),
            protocol: protocol.clone(),
            kind,
            lead_s,
            switch_s: arm.reach_start_s + protocol.switch_after_reach_start_s,
            offset: None,
        }
    }

    fn template(&self, t: f64) -> TrajectoryPoint {
        let a = &self.arm;
        let (q, v, acc) = mj_full(
            t - a.reach_start_s,
            a.reach_duration_s,
            a.reach_amplitude_rad,
        );
        TrajectoryPoint {
            position_rad: q,
            velocity_rad_s: v,
            acceleration_rad_s2: acc,
            jerk_rad_s3: 0.0,
        }
    }

    fn reference(&self, t: f64, offset: f64) -> TrajectoryPoint {
        let mut p = self.template(t);
        p.position_rad += offset;
        if let TrialKind::Perturbed { onset_s } = self.kind {
            let d = self.protocol.perturbation(t - onset_s);
            p.position_rad += d.position_rad;
            p.velocity_rad_s += d.velocity_rad_s;
            p.acceleration_rad_s2 += d.acceleration_rad_s2;
        }
        p
    }

    /// The command of the period at `t_s` (time since the trial's start, k·T) with the encoder's
    /// q_load of that period.
    pub fn at(&mut self, t_s: f64, q_measured_rad: f64) -> TrialCommand {
        let tracking = self.kind != TrialKind::Transparent && t_s >= self.switch_s;
        if !tracking {
            return TrialCommand {
                command: DiagnosticCommand::Transparent,
                q_reference_rad: f64::NAN,
                tracking,
            };
        }
        let template = self.template(t_s).position_rad;
        let off = *self.offset.get_or_insert(q_measured_rad - template);
        let now = self.reference(t_s, off);
        let ahead = self.reference(t_s + self.lead_s, off);
        TrialCommand {
            command: DiagnosticCommand::Track { now, ahead },
            q_reference_rad: now.position_rad,
            tracking,
        }
    }
}

fn run_trial(
    setup: &Setup,
    gains: &DiagnosticGains,
    family: DiagnosticFamily,
    arm: &ArmParams,
    protocol: &Protocol,
    plan: TrialPlan,
) -> Result<Vec<TrialSample>, LoopError> {
    let mut arm = arm.clone();
    arm.torque_sensor_seed = plan.sensor_seed;
    let params = plant_for(family, &setup.plant, &arm);
    let mut plant = Plant::new(params)?;
    let mut ctrl =
        DiagnosticController::new(family, gains.family(family).clone(), setup.torque.clone())?;
    let h = setup.torque.period_s;
    let lead = gains.family(family).tracking.lead_s;
    let n = trial_periods(protocol, h);
    let mut commands = TrialCommands::new(&arm, protocol, plan.kind, lead);
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let t = k as f64 * h;
        let measured = plant.measure();
        let tau_meas = plant
            .measure_interaction_torque_nm()
            .ok_or_else(|| LoopError::Setup("the diagnostic plant has no arm".into()))?;
        let truth = plant.outputs();
        let arm_out = plant
            .arm_outputs()
            .ok_or_else(|| LoopError::Setup("the diagnostic plant has no arm".into()))?;
        let fb = feedback_from(&measured);
        let c = commands.at(t, measured.q_load_rad);
        let (u, _state, terms) = ctrl.update(c.command, &fb, tau_meas);
        out.push(TrialSample {
            t_s: t,
            q_measured_rad: measured.q_load_rad,
            torque_interaction_measured_nm: tau_meas,
            q_rad: truth.q_load_rad,
            torque_interaction_nm: arm_out.interaction_torque_nm,
            equilibrium_rad: arm_out.equilibrium_rad,
            q_reference_rad: c.q_reference_rad,
            tracking: c.tracking,
            torque_reference_nm: terms.torque_reference_nm,
            u_v: u,
        });
        plant.advance(u, h)?;
    }
    Ok(out)
}

/// Transparency during the reach.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TransparencyResult {
    /// RMS and peak of the true interaction torque over the reach [t_0, t_0 + T]
    pub rms_nm: f64,
    pub peak_nm: f64,
    /// largest |q − q_eq| during the reach (how far the exoskeleton held the arm back)
    pub lag_rad: f64,
}

/// One perturbation repetition.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Repetition {
    pub onset_s: f64,
    /// achieved perturbation: peak Δq (largest |Δq| before the return) and its rise time from 10 % to
    /// 90 % of the commanded amplitude
    pub peak_rad: f64,
    pub rise_s: f64,
    pub estimate: Option<ImpedanceEstimate>,
    pub error: Option<String>,
}

/// mean and sample standard deviation
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Spread {
    pub mean: f64,
    pub sd: f64,
}

impl Spread {
    pub fn of(values: &[f64]) -> Spread {
        if values.is_empty() {
            return Spread {
                mean: f64::NAN,
                sd: f64::NAN,
            };
        }
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let sd = if values.len() > 1 {
            (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
        } else {
            0.0
        };
        Spread { mean, sd }
    }
}

/// The identification of one family under one condition, against the truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IdentificationResult {
    pub inertia_kg_m2: Spread,
    pub damping_nm_s_per_rad: Spread,
    pub stiffness_nm_per_rad: Spread,
    pub reflex_gain_nm_s_per_rad: Spread,
    pub reflex_delay_s: Spread,
    pub vaf_percent: Spread,
    pub peak_rad: Spread,
    pub rise_s: Spread,
    /// errors of the means, relative (J, B, K) and absolute (delay, s)
    pub inertia_error: f64,
    pub damping_error: f64,
    pub stiffness_error: f64,
    pub delay_error_s: f64,
    pub repetitions: Vec<Repetition>,
}

/// Everything of one family under one condition.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FamilyResult {
    pub family: DiagnosticFamily,
    pub condition: String,
    pub transparency: TransparencyResult,
    pub identification: IdentificationResult,
    pub truth: ArmParams,
    /// the transparent reach and the first repetition with its baseline, for figures
    #[serde(skip)]
    pub reach: Vec<TrialSample>,
    #[serde(skip)]
    pub perturbed: Vec<TrialSample>,
    #[serde(skip)]
    pub baseline: Vec<TrialSample>,
}

/// Seeded onset times, one per repetition.
pub fn onsets(protocol: &Protocol, arm: &ArmParams) -> Vec<f64> {
    let mut rng = SplitMix64::new(protocol.seed);
    let switch_s = arm.reach_start_s + protocol.switch_after_reach_start_s;
    let [a, b] = protocol.onset_window_s;
    (0..protocol.repetitions)
        .map(|_| {
            // whole milliseconds, so every onset lies on a controller period
            let t = switch_s + a + (b - a) * rng.next_unit();
            (t * 1e3).round() / 1e3
        })
        .collect()
}

fn transparency(reach: &[TrialSample], arm: &ArmParams) -> TransparencyResult {
    let t0 = arm.reach_start_s;
    let t1 = t0 + arm.reach_duration_s;
    let during: Vec<&TrialSample> = reach
        .iter()
        .filter(|s| s.t_s >= t0 && s.t_s <= t1)
        .collect();
    let n = during.len().max(1) as f64;
    TransparencyResult {
        rms_nm: (during
            .iter()
            .map(|s| s.torque_interaction_nm.powi(2))
            .sum::<f64>()
            / n)
            .sqrt(),
        peak_nm: during
            .iter()
            .map(|s| s.torque_interaction_nm.abs())
            .fold(0.0, f64::max),
        lag_rad: during
            .iter()
            .map(|s| (s.q_rad - s.equilibrium_rad).abs())
            .fold(0.0, f64::max),
    }
}

/// Why the measurement of one family under one condition failed: a refused protocol, or a
/// closed loop that could not run.
#[derive(Debug, thiserror::Error)]
pub enum FamilyError {
    #[error(transparent)]
    Protocol(#[from] ProtocolError),
    #[error(transparent)]
    Loop(#[from] LoopError),
}

/// Runs the whole measurement for one family under one condition: the transparent reach, the
/// baselines, the perturbed repetitions and their identification.
pub fn run_family(
    setup: &Setup,
    gains: &DiagnosticGains,
    family: DiagnosticFamily,
    condition: &Condition,
    protocol: &Protocol,
) -> Result<FamilyResult, FamilyError> {
    protocol.validate()?;
    let arm = &condition.arm;
    let trials = trial_plans(protocol, arm)
        .into_iter()
        .map(|plan| {
            run_trial(setup, gains, family, arm, protocol, plan).map(|samples| (plan, samples))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(
        analyse(family, condition, protocol, setup.torque.period_s, trials)
            .map_err(|e| LoopError::Setup(e.to_string()))?,
    )
}

/// The trials of [`trial_plans`] do not fit the protocol.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("diagnostic trials: {0}")]
pub struct TrialsError(pub String);

/// The transparency of the reach and the identification of every repetition against its baseline
/// (the mean of the baselines), from the recorded trials in the order of [`trial_plans`]; where
/// they were recorded (in-process or on the node graph) does not matter.
pub fn analyse(
    family: DiagnosticFamily,
    condition: &Condition,
    protocol: &Protocol,
    period_s: f64,
    trials: Vec<(TrialPlan, Vec<TrialSample>)>,
) -> Result<FamilyResult, TrialsError> {
    let arm = &condition.arm;
    let h = period_s;
    let mut reach: Option<Vec<TrialSample>> = None;
    let mut baselines: Vec<Vec<TrialSample>> = Vec::new();
    let mut perturbed: Vec<(f64, Vec<TrialSample>)> = Vec::new();
    for (plan, samples) in trials {
        match plan.kind {
            TrialKind::Transparent => reach = Some(samples),
            TrialKind::Baseline => baselines.push(samples),
            TrialKind::Perturbed { onset_s } => perturbed.push((onset_s, samples)),
        }
    }
    let reach = reach.ok_or_else(|| TrialsError("no transparent reach".into()))?;
    if baselines.is_empty() || perturbed.is_empty() {
        return Err(TrialsError(
            "at least one baseline and one perturbed trial are needed".into(),
        ));
    }
    let n = baselines[0].len();
    if baselines
        .iter()
        .chain(perturbed.iter().map(|(_, t)| t))
        .any(|t| t.len() != n)
    {
        return Err(TrialsError(format!(
            "every baseline and perturbed trial must have {n} periods"
        )));
    }
    let n = baselines[0].len();
    let mean_of = |f: &dyn Fn(&TrialSample) -> f64| -> Vec<f64> {
        (0..n)
            .map(|i| baselines.iter().map(|b| f(&b[i])).sum::<f64>() / baselines.len() as f64)
            .collect()
    };
    let base_q = mean_of(&|s| s.q_measured_rad);
    let base_tau = mean_of(&|s| s.torque_interaction_measured_nm);
    let mut reps = Vec::new();
    let mut first_perturbed = Vec::new();
    for (r, (onset_s, trial)) in perturbed.into_iter().enumerate() {
        let i0 = ((onset_s - protocol.window_before_s) / h).round().max(0.0) as usize;
        let i1 = (((onset_s + protocol.window_after_s) / h).round() as usize).min(n);
        let dq: Vec<f64> = (i0..i1)
            .map(|i| trial[i].q_measured_rad - base_q[i])
            .collect();
        let dtau: Vec<f64> = (i0..i1)
            .map(|i| trial[i].torque_interaction_measured_nm - base_tau[i])
            .collect();
        // achieved perturbation: peak Δq before the return, 10–90 % rise from the onset
        let ramp_end =
            ((protocol.window_before_s + protocol.ramp_s + protocol.hold_s) / h) as usize;
        let hold = &dq[..ramp_end.min(dq.len())];
        let peak = hold
            .iter()
            .cloned()
            .fold(0.0_f64, |m, v| if v.abs() > m.abs() { v } else { m });
        // levels of the commanded amplitude (an overshooting response is not credited with a
        // shorter rise)
        let amp = protocol.amplitude_rad.abs();
        let cross = |level: f64| {
            hold.iter()
                .position(|v| v.abs() >= level * amp)
                .map(|i| i as f64 * h)
        };
        let rise_s = match (cross(0.1), cross(0.9)) {
            (Some(a), Some(b)) => b - a,
            _ => f64::NAN,
        };
        let (estimate, error) = match identify(&dq, &dtau, &protocol.identification) {
            Ok(e) => (Some(e), None),
            Err(e) => (None, Some(e.to_string())),
        };
        reps.push(Repetition {
            onset_s,
            peak_rad: peak,
            rise_s,
            estimate,
            error,
        });
        if r == 0 {
            first_perturbed = trial;
        }
    }
    let est: Vec<ImpedanceEstimate> = reps.iter().filter_map(|r| r.estimate).collect();
    let sp =
        |f: &dyn Fn(&ImpedanceEstimate) -> f64| Spread::of(&est.iter().map(f).collect::<Vec<_>>());
    let inertia = sp(&|e| e.inertia_kg_m2);
    let damping = sp(&|e| e.damping_nm_s_per_rad);
    let stiffness = sp(&|e| e.stiffness_nm_per_rad);
    let delay = sp(&|e| e.reflex_delay_s);
    let rel = |est: f64, truth: f64| (est - truth) / truth;
    let identification = IdentificationResult {
        inertia_error: rel(inertia.mean, arm.inertia_kg_m2),
        damping_error: rel(damping.mean, arm.damping_nm_s_per_rad),
        stiffness_error: rel(stiffness.mean, arm.stiffness_nm_per_rad),
        delay_error_s: delay.mean - arm.reflex_delay_s,
        inertia_kg_m2: inertia,
        damping_nm_s_per_rad: damping,
        stiffness_nm_per_rad: stiffness,
        reflex_gain_nm_s_per_rad: sp(&|e| e.reflex_gain_nm_s_per_rad),
        reflex_delay_s: delay,
        vaf_percent: sp(&|e| e.vaf_percent),
        peak_rad: Spread::of(&reps.iter().map(|r| r.peak_rad).collect::<Vec<_>>()),
        rise_s: Spread::of(&reps.iter().map(|r| r.rise_s).collect::<Vec<_>>()),
        repetitions: reps,
    };
    Ok(FamilyResult {
        family,
        condition: condition.name.clone(),
        transparency: transparency(&reach, arm),
        identification,
        truth: arm.clone(),
        reach,
        perturbed: first_perturbed,
        baseline: baselines.swap_remove(0),
    })
}

/// The targets of issue 16 (the best family must meet them; the table shows all three).
pub struct Targets;

impl Targets {
    /// transparent-mode RMS interaction torque during the reach, N·m
    pub const TRANSPARENT_RMS_NM: f64 = 0.5;
    /// relative error of the identified stiffness and damping
    pub const STIFFNESS_DAMPING_ERROR: f64 = 0.10;
    /// relative error of the identified inertia
    pub const INERTIA_ERROR: f64 = 0.20;
    /// error of the identified reflex delay, s
    pub const DELAY_ERROR_S: f64 = 0.005;
}

/// Which targets one family meets under one condition.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct TargetsMet {
    pub transparent_rms: bool,
    pub stiffness_and_damping: bool,
    pub inertia: bool,
    pub delay: bool,
}

impl FamilyResult {
    /// `D-<condition id>-<family>`, the experiment id in the main job's matrix
    pub fn experiment_id(&self, condition_id: &str) -> String {
        format!("D-{condition_id}-{}", self.family.label().to_uppercase())
    }
    pub fn targets_met(&self) -> TargetsMet {
        let i = &self.identification;
        TargetsMet {
            transparent_rms: self.transparency.rms_nm <= Targets::TRANSPARENT_RMS_NM,
            stiffness_and_damping: i.stiffness_error.abs() <= Targets::STIFFNESS_DAMPING_ERROR
                && i.damping_error.abs() <= Targets::STIFFNESS_DAMPING_ERROR,
            inertia: i.inertia_error.abs() <= Targets::INERTIA_ERROR,
            delay: i.delay_error_s.abs() <= Targets::DELAY_ERROR_S,
        }
    }
}

/// Everything the study's `--set` options can change.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudyConfig {
    pub gains: DiagnosticGains,
    pub protocol: Protocol,
    pub arm: ArmParams,
    /// the families' torque loops (from the torque controller's parameters)
    pub torque: limbact_control::TorqueControllerParams,
}

impl StudyConfig {
    /// The defaults, with the arm and the torque loops of `setup`.
    pub fn from_setup(setup: &Setup) -> Self {
        Self {
            gains: DiagnosticGains::default(),
            protocol: Protocol::default(),
            arm: setup.plant.arm.clone(),
            torque: setup.torque.clone(),
        }
    }

    /// Sets `NAME=VALUE` (dotted path, a number or JSON value), e.g.
    /// `gains.seha.transparent.interaction_p=2` or `arm.stiffness_nm_per_rad=20`.
    pub fn apply_set(&mut self, set: &str) -> Result<(), StudyError> {
        let bad = |reason: String| StudyError::Set {
            set: set.to_string(),
            reason,
        };
        let (path, value) = set
            .split_once('=')
            .ok_or_else(|| bad("expected NAME=VALUE".into()))?;
        let mut root = serde_json::to_value(&*self).map_err(|e| bad(e.to_string()))?;
        let mut node = &mut root;
        for part in path.split('.') {
            node = node
                .get_mut(part)
                .ok_or_else(|| bad(format!("no field '{part}' in '{path}'")))?;
        }
        *node = serde_json::from_str(value)
            .map_err(|e| bad(format!("value '{value}' is not a number/JSON: {e}")))?;
        *self = serde_json::from_value(root).map_err(|e| bad(e.to_string()))?;
        Ok(())
    }

    pub fn validate(&self) -> Result<(), StudyError> {
        let invalid = |group: &'static str| {
            move |e: &dyn std::fmt::Display| StudyError::Invalid {
                group,
                reason: e.to_string(),
            }
        };
        self.torque
            .validate()
            .map_err(|e| invalid("torque_controller")(&e))?;
        self.gains.validate().map_err(|e| invalid("gains")(&e))?;
        self.arm.validate().map_err(|e| invalid("arm")(&e))?;
        self.protocol
            .validate()
            .map_err(|e| invalid("protocol")(&e))
    }
}

/// A study the diagnostic measurement refuses or cannot finish: the `--set`, the group of
/// parameters, or the condition and family it failed on.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    #[error("--set '{set}': {reason}")]
    Set { set: String, reason: String },
    #[error("{group}: {reason}")]
    Invalid { group: &'static str, reason: String },
    #[error("{condition} / {family}: {source}")]
    Run {
        condition: String,
        family: String,
        #[source]
        source: Box<FamilyError>,
    },
}

/// One family under one condition of a study.
#[derive(Debug, Clone, PartialEq)]
pub struct StudyRun {
    pub condition: Condition,
    pub result: FamilyResult,
}

impl StudyRun {
    pub fn experiment_id(&self) -> String {
        self.result.experiment_id(&self.condition.id)
    }
}

/// Runs the study: every family under every condition (the relaxed arm only with
/// `nominal_only`), in that order; `progress` is called before each run.
pub fn run_study(
    setup: &Setup,
    config: &StudyConfig,
    families: &[DiagnosticFamily],
    nominal_only: bool,
    mut progress: impl FnMut(&Condition, DiagnosticFamily),
) -> Result<Vec<StudyRun>, StudyError> {
    config.validate()?;
    let mut setup = setup.clone();
    setup.torque = config.torque.clone();
    let mut conditions = Condition::study(&config.arm);
    if nominal_only {
        conditions.truncate(1);
    }
    let mut runs = Vec::new();
    for c in conditions {
        for &f in families {
            progress(&c, f);
            let result =
                run_family(&setup, &config.gains, f, &c, &config.protocol).map_err(|e| {
                    StudyError::Run {
                        condition: c.name.clone(),
                        family: f.label().to_string(),
                        source: Box::new(e),
                    }
                })?;
            runs.push(StudyRun {
                condition: c.clone(),
                result,
            });
        }
    }
    Ok(runs)
}
