//! The closed loop in one process: plant → sensors → (position loop) → torque loop → valve, one
//! controller period at a time, zero-order hold on the valve command. It runs the nodes' own cores
//! (`limbact_cores`: the plant behind its actuator guard, the controllers behind their reference
//! gates, each period's inputs stamped as on the graph), so the node graph in lockstep and this loop
//! are one implementation and give the same numbers.

use crate::matrix::{ControllerFamily, ExperimentSpec, LoopKind};
use crate::metrics::{chirp_bode, rms_error, step_metrics, BodePoint, StepMetrics};
use crate::reference::Reference;
use limbact_control::{
    GainError, JointFeedback, LoopState, PositionCommand, PositionControllerParams,
    TorqueControllerParams, TorqueMode,
};
use limbact_cores::controller::{
    position_gate_defaults, torque_gate_defaults, Answer, ControllerCore, PositionControllerCore,
    PositionInput, PositionLaw, TorqueControllerCore, TorqueInput, TorqueLaw,
};
use limbact_cores::plant::{PlantConfig, PlantCore, PlantCoreError, PlantSample};
use limbact_cores::Pacing;
use limbact_hydraulics::{
    LoadCondition, Measurement, Mechanics, Plant, PlantError, PlantOutputs, PlantParams,
};
use limbact_safety::GuardParams;
use serde::{Deserialize, Serialize};

#[derive(Debug, thiserror::Error)]
pub enum LoopError {
    #[error("plant: {0}")]
    Plant(#[from] PlantError),
    #[error(transparent)]
    PlantCore(#[from] PlantCoreError),
    #[error("the {0} gave no answer for period {1} ns")]
    NoAnswer(&'static str, u64),
    #[error("controller parameter {0}")]
    Gains(#[from] GainError),
    #[error("{0}")]
    Setup(String),
}

/// Plant and controller parameters for a whole study (the contents of `params/`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Setup {
    pub plant: PlantParams,
    pub torque: TorqueControllerParams,
    pub position: PositionControllerParams,
}

impl Setup {
    /// The configuration an experiment needs: mechanics and load condition of the plant, modes of the
    /// controllers (gains untouched).
    pub fn for_experiment(&self, spec: &ExperimentSpec) -> Setup {
        let mut s = self.clone();
        s.plant.mechanics = match spec.controller {
            ControllerFamily::Seha => Mechanics::Seha,
            // the MBFF family is a model-based controller too: rigid mechanics (no spring), the
            // plant on which the MB inverse is exact and the 11 ms physical rise is possible
            ControllerFamily::Mb | ControllerFamily::Mbff => Mechanics::Rigid,
        };
        s.plant.load = match spec.loop_kind {
            LoopKind::Torque => LoadCondition::Blocked,
            LoopKind::Position => LoadCondition::Free,
        };
        s.torque.mode = match spec.controller {
            ControllerFamily::Seha => TorqueMode::SehaPi,
            ControllerFamily::Mb => TorqueMode::Mb,
            ControllerFamily::Mbff => TorqueMode::MbFeedforward,
        };
        s.position.mode = spec.position_mode;
        s
    }

    /// Loads `plant_sim`, `torque_controller` and `position_controller` sections from parameter files
    /// (later files win); a node with no section keeps the reference values.
    pub fn load(files: &[limbact_params::ParamsFile]) -> Result<Setup, LoopError> {
        let names: Vec<String> = files
            .iter()
            .map(|f| f.path().display().to_string())
            .collect();
        let names = names.join(", ");
        fn section<T: serde::de::DeserializeOwned>(
            files: &[limbact_params::ParamsFile],
            names: &str,
            node: &str,
        ) -> Result<T, LoopError> {
            limbact_params::deserialize_mapping(limbact_params::merged_for_node(
                files,
                &format!("/{node}"),
            ))
            .map_err(|e| LoopError::Setup(format!("{names}: {node}: {e}")))
        }
        let plant: PlantParams = section(files, &names, "plant_sim")?;
        let torque: TorqueControllerParams = section(files, &names, "torque_controller")?;
        let position: PositionControllerParams = section(files, &names, "position_controller")?;
        plant
            .validate()
            .map_err(|e| LoopError::Setup(format!("{names}: plant_sim: {e}")))?;
        torque
            .validate()
            .map_err(|e| LoopError::Setup(format!("{names}: torque_controller: {e}")))?;
        position
            .validate()
            .map_err(|e| LoopError::Setup(format!("{names}: position_controller: {e}")))?;
        Ok(Setup {
            plant,
            torque,
            position,
        })
    }
}

/// Sensor values in the form the controllers take.
pub fn feedback_from(m: &Measurement) -> JointFeedback {
    JointFeedback {
        q_act_rad: m.q_act_rad,
        qd_act_rad_s: m.qd_act_rad_s,
        q_load_rad: m.q_load_rad,
        qd_load_rad_s: m.qd_load_rad_s,
        chamber_pressure_a_pa: m.chamber_pressure_a_pa,
        chamber_pressure_b_pa: m.chamber_pressure_b_pa,
        torque_spring_nm: m.torque_spring_nm,
    }
}

/// Everything about one controller period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub time_s: f64,
    pub reference: f64,
    pub reference_rate: f64,
    /// the torque reference given to the torque loop (the chirp, or the position loop's output)
    pub torque_reference_nm: f64,
    /// valve command sent for this period
    pub u_v: f64,
    pub measured: Measurement,
    pub truth: PlantOutputs,
    pub torque_loop: LoopState,
    pub position_loop: Option<LoopState>,
}

/// The signal the metrics judge: spring torque (SEHA) or V_r·ΔP (MB) in torque experiments, q_load in
/// position experiments; true values, not quantised.
pub fn judged_output(spec: &ExperimentSpec, s: &Sample) -> f64 {
    match (spec.loop_kind, spec.controller) {
        (LoopKind::Torque, ControllerFamily::Seha) => s.truth.torque_spring_nm,
        (LoopKind::Torque, ControllerFamily::Mb | ControllerFamily::Mbff) => s.truth.torque_act_nm,
        (LoopKind::Position, _) => s.truth.q_load_rad,
    }
}

/// The nodes' cores of one run, wired as the experiment needs.
pub struct ClosedLoop {
    plant: PlantCore,
    torque: TorqueControllerCore,
    position: Option<PositionControllerCore>,
    /// Anti-windup across the cascade (decision 0013): after the torque loop's update the position
    /// loop holds its integrator against the torque loop's saturation, as the graph's position
    /// controller does with `torque_controller/state` (the same core takes the answer here). On by
    /// default; off only to measure what it does.
    pub cascade_antiwindup: bool,
    period_s: f64,
}

/// The torque core's answer to a period: the plant's pressures and joints, and the reference.
fn torque_answer(
    torque: &mut TorqueControllerCore,
    s: &PlantSample,
    torque_nm: f64,
    rate_nm_s: f64,
) -> Result<Answer<f64>, LoopError> {
    let k = s.stamp_ns;
    let m = &s.measured;
    torque.input(k, TorqueInput::PressureA(m.chamber_pressure_a_pa));
    torque.input(k, TorqueInput::PressureB(m.chamber_pressure_b_pa));
    torque.input(k, TorqueInput::Joints(s.joint_feedback()));
    let reference = TorqueInput::Reference {
        torque_nm,
        rate_nm_s,
    };
    torque
        .input(k, reference)
        .ok_or(LoopError::NoAnswer("torque controller", k))
}

impl ClosedLoop {
    pub fn new(setup: &Setup, loop_kind: LoopKind) -> Result<Self, LoopError> {
        if setup.torque.period_s != setup.position.period_s {
            return Err(LoopError::Setup(format!(
                "torque and position controller periods differ: {} vs {} s",
                setup.torque.period_s, setup.position.period_s
            )));
        }
        let period_s = setup.torque.period_s;
        let plant = PlantCore::new(
            PlantConfig {
                plant: setup.plant.clone(),
                guard: GuardParams::default(),
                period_s,
                pacing: Pacing::Lockstep,
                autostart: true,
            },
            0,
        )?;
        let torque = ControllerCore::new(
            TorqueLaw::new(setup.torque.clone())?,
            torque_gate_defaults(),
            Pacing::Lockstep,
        );
        let position = match loop_kind {
            LoopKind::Torque => None,
            LoopKind::Position => Some(ControllerCore::new(
                PositionLaw::new(setup.position.clone())?,
                position_gate_defaults(),
                Pacing::Lockstep,
            )),
        };
        Ok(Self {
            plant,
            torque,
            position,
            cascade_antiwindup: true,
            period_s,
        })
    }

    pub fn period_s(&self) -> f64 {
        self.period_s
    }

    /// The plant as it is now.
    pub fn plant(&self) -> &Plant {
        self.plant.plant()
    }

    /// One period: the plant's sample of period k, the controllers' answers stamped k, the
    /// command held over the period.
    pub fn step(&mut self, reference: f64, reference_rate: f64) -> Result<Sample, LoopError> {
        let s = *self.plant.current();
        let k = s.stamp_ns;
        let time_s = self.plant.periods() as f64 * self.period_s;
        let (u_v, torque_reference_nm, torque_loop, position_loop) = match &mut self.position {
            None => {
                let a = torque_answer(&mut self.torque, &s, reference, reference_rate)?;
                (a.output, reference, a.state.unwrap_or_default(), None)
            }
            Some(pos) => {
                pos.input(k, PositionInput::Joints(s.joint_feedback()));
                let r = PositionInput::Reference {
                    position_rad: reference,
                };
                let a = pos
                    .input(k, r)
                    .ok_or(LoopError::NoAnswer("position controller", k))?;
                match a.output {
                    PositionCommand::Valve { u_v } => (u_v, 0.0, LoopState::default(), a.state),
                    PositionCommand::Torque {
                        torque_nm,
                        rate_nm_s,
                    } => {
                        let t = torque_answer(&mut self.torque, &s, torque_nm, rate_nm_s)?;
                        let torque_loop = t.state.unwrap_or_default();
                        // the torque loop's answer, as `torque_controller/state` brings it on the
                        // graph (direction 0: nothing held, as with the anti-windup off)
                        let saturation_direction = if self.cascade_antiwindup {
                            torque_loop.saturation_direction
                        } else {
                            0.0
                        };
                        let answer = PositionInput::InnerAnswer {
                            saturation_direction,
                        };
                        pos.input(k, answer);
                        (t.output, torque_nm, torque_loop, a.state)
                    }
                }
            }
        };
        self.plant.command(k, Ok(k), u_v);
        self.plant.advance(k)?;
        Ok(Sample {
            time_s,
            reference,
            reference_rate,
            torque_reference_nm,
            u_v,
            measured: s.measured,
            truth: s.truth,
            torque_loop,
            position_loop,
        })
    }
}

/// Metrics of one experiment, in the shape of `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExperimentResult {
    pub id: String,
    #[serde(rename = "loop")]
    pub loop_kind: LoopKind,
    pub controller: ControllerFamily,
    pub amplitude: f64,
    #[serde(flatten)]
    pub metrics: ResultMetrics,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ResultMetrics {
    Torque {
        rms_error: f64,
        bode: Vec<BodePoint>,
    },
    Position(StepMetrics),
}

/// A finished run: every period's sample and the metrics.
pub struct RunRecord {
    pub spec: ExperimentSpec,
    pub samples: Vec<Sample>,
    pub result: ExperimentResult,
}

/// Number of controller periods in an experiment.
pub fn period_count(spec: &ExperimentSpec, period_s: f64) -> usize {
    (spec.duration_s / period_s).round() as usize
}

/// Computes the metrics of a recorded run (shared with the scenario node).
pub fn evaluate(
    spec: &ExperimentSpec,
    times: &[f64],
    reference: &[f64],
    output: &[f64],
) -> ExperimentResult {
    let metrics = match spec.reference {
        Reference::Chirp(c) => ResultMetrics::Torque {
            rms_error: rms_error(reference, output),
            bode: chirp_bode(times, reference, output, &c, &spec.bode_frequencies_hz),
        },
        Reference::Step(s) => {
            ResultMetrics::Position(step_metrics(times, output, s.amplitude, s.start_s))
        }
    };
    ExperimentResult {
        id: spec.id.clone(),
        loop_kind: spec.loop_kind,
        controller: spec.controller,
        amplitude: spec.amplitude,
        metrics,
    }
}

/// Runs one experiment of the matrix in-process. `on_progress(done, total)` is called every 100
/// periods.
pub fn run_experiment(
    spec: &ExperimentSpec,
    setup: &Setup,
    mut on_progress: impl FnMut(usize, usize),
) -> Result<RunRecord, LoopError> {
    let setup = setup.for_experiment(spec);
    let mut cl = ClosedLoop::new(&setup, spec.loop_kind)?;
    let n = period_count(spec, cl.period_s());
    let mut samples = Vec::with_capacity(n);
    for k in 0..n {
        let t = k as f64 * cl.period_s();
        let s = cl.step(spec.reference.value(t), spec.reference.rate(t))?;
        samples.push(s);
        if k % 100 == 99 {
            on_progress(k + 1, n);
        }
    }
    let times: Vec<f64> = samples.iter().map(|s| s.time_s).collect();
    let reference: Vec<f64> = samples.iter().map(|s| s.reference).collect();
    let output: Vec<f64> = samples.iter().map(|s| judged_output(spec, s)).collect();
    let result = evaluate(spec, &times, &reference, &output);
    Ok(RunRecord {
        spec: spec.clone(),
        samples,
        result,
    })
}
