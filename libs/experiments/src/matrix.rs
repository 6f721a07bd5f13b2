//! The experiment matrix of `shared/design/experiments.md`.

use crate::reference::{LinearChirp, Reference, Step};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LoopKind {
    Torque,
    Position,
}

/// Which controller family runs the experiment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ControllerFamily {
    /// PI on the series elastic actuator (SEHA mechanics)
    Seha,
    /// model-based controller, eq. 19 (rigid mechanics)
    Mb,
    /// beyond the paper (rigid mechanics): MB torque loop with ΔṖ_r feed-forward; position by a
    /// smooth trajectory with inverse-model feed-forward (`docs/beyond-the-paper.md`)
    Mbff,
}

impl ControllerFamily {
    pub fn tag(&self) -> &'static str {
        match self {
            ControllerFamily::Seha => "SEHA",
            ControllerFamily::Mb => "MB",
            ControllerFamily::Mbff => "MBFF",
        }
    }
}

/// One experiment: what runs, against which reference, for how long.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExperimentSpec {
    pub id: String,
    #[serde(rename = "loop")]
    pub loop_kind: LoopKind,
    pub controller: ControllerFamily,
    /// N·m for torque experiments, rad for position steps
    pub amplitude: f64,
    pub reference: Reference,
    pub duration_s: f64,
    /// frequencies at which a chirp's gain and phase are reported
    pub bode_frequencies_hz: Vec<f64>,
    /// position loop structure used for this experiment
    pub position_mode: limbact_control::PositionMode,
}

/// The matrix's settings; the defaults are the full matrix of experiments.md.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MatrixConfig {
    pub chirp_amplitudes_nm: Vec<f64>,
    pub chirp_start_frequency_hz: f64,
    pub chirp_end_frequency_hz: f64,
    pub chirp_duration_s: f64,
    pub step_amplitudes_rad: Vec<f64>,
    /// the step is applied this long after the start, so the record shows the joint at rest first
    pub step_start_s: f64,
    pub step_duration_s: f64,
    pub bode_frequencies_hz: Vec<f64>,
    pub controllers: Vec<ControllerFamily>,
    /// position structure of the SEHA column: the paper's direct PI (`seha_pi`) or the cascade
    pub seha_position_mode: limbact_control::PositionMode,
}

impl Default for MatrixConfig {
    fn default() -> Self {
        Self {
            chirp_amplitudes_nm: vec![5.0, 15.0, 50.0],
            chirp_start_frequency_hz: 1.0,
            chirp_end_frequency_hz: 10.0,
            chirp_duration_s: 10.0,
            step_amplitudes_rad: vec![0.010, 0.025, 0.050, 0.100, 0.200],
            step_start_s: 0.05,
            step_duration_s: 1.5,
            bode_frequencies_hz: (1..=10).map(|f| f as f64).collect(),
            controllers: vec![
                ControllerFamily::Seha,
                ControllerFamily::Mb,
                ControllerFamily::Mbff,
            ],
            seha_position_mode: limbact_control::PositionMode::SehaPi,
        }
    }
}

/// `T-MB-50`, `P-SEHA-25` (torque in N·m, steps in mrad).
pub fn experiment_id(loop_kind: LoopKind, controller: ControllerFamily, amplitude: f64) -> String {
    match loop_kind {
        LoopKind::Torque => format!("T-{}-{}", controller.tag(), trim_number(amplitude)),
        LoopKind::Position => format!("P-{}-{}", controller.tag(), trim_number(amplitude * 1000.0)),
    }
}

fn trim_number(x: f64) -> String {
    let r = (x * 1000.0).round() / 1000.0;
    if r.fract() == 0.0 {
        format!("{}", r as i64)
    } else {
        format!("{r}")
    }
}

impl MatrixConfig {
    /// Every experiment, torque chirps first, in the order of experiments.md.
    pub fn experiments(&self) -> Vec<ExperimentSpec> {
        let mut out = Vec::new();
        for &c in &self.controllers {
            for &a in &self.chirp_amplitudes_nm {
                let chirp = LinearChirp {
                    amplitude: a,
                    start_frequency_hz: self.chirp_start_frequency_hz,
                    end_frequency_hz: self.chirp_end_frequency_hz,
                    duration_s: self.chirp_duration_s,
                };
                out.push(ExperimentSpec {
                    id: experiment_id(LoopKind::Torque, c, a),
                    loop_kind: LoopKind::Torque,
                    controller: c,
                    amplitude: a,
                    reference: Reference::Chirp(chirp),
                    duration_s: self.chirp_duration_s,
                    bode_frequencies_hz: self
                        .bode_frequencies_hz
                        .iter()
                        .cloned()
                        .filter(|f| {
                            *f >= self.chirp_start_frequency_hz && *f <= self.chirp_end_frequency_hz
                        })
                        .collect(),
                    position_mode: self.position_mode_for(c),
                });
            }
        }
        for &c in &self.controllers {
            for &a in &self.step_amplitudes_rad {
                out.push(ExperimentSpec {
                    id: experiment_id(LoopKind::Position, c, a),
                    loop_kind: LoopKind::Position,
                    controller: c,
                    amplitude: a,
                    reference: Reference::Step(Step {
                        amplitude: a,
                        start_s: self.step_start_s,
                    }),
                    duration_s: self.step_start_s + self.step_duration_s,
                    bode_frequencies_hz: vec![],
                    position_mode: self.position_mode_for(c),
                });
            }
        }
        out
    }

    pub fn position_mode_for(&self, c: ControllerFamily) -> limbact_control::PositionMode {
        match c {
            ControllerFamily::Seha => self.seha_position_mode,
            ControllerFamily::Mb => limbact_control::PositionMode::MbCascade,
            ControllerFamily::Mbff => limbact_control::PositionMode::MbTrajectory,
        }
    }

    pub fn find(&self, id: &str) -> Option<ExperimentSpec> {
        self.experiments().into_iter().find(|e| e.id == id)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_full_matrix_has_the_sixteen_ids_of_experiments_md() {
        let paper = MatrixConfig {
            controllers: vec![ControllerFamily::Seha, ControllerFamily::Mb],
            ..MatrixConfig::default()
        };
        let ids: Vec<String> = paper.experiments().into_iter().map(|e| e.id).collect();
        assert_eq!(
            ids,
            [
                "T-SEHA-5",
                "T-SEHA-15",
                "T-SEHA-50",
                "T-MB-5",
                "T-MB-15",
                "T-MB-50",
                "P-SEHA-10",
                "P-SEHA-25",
                "P-SEHA-50",
                "P-SEHA-100",
                "P-SEHA-200",
                "P-MB-10",
                "P-MB-25",
                "P-MB-50",
                "P-MB-100",
                "P-MB-200"
            ]
        );
        let e = MatrixConfig::default().find("P-MB-50").unwrap();
        assert_eq!(e.amplitude, 0.05);
        assert!(MatrixConfig::default().find("P-MB-51").is_none());
    }

    #[test]
    fn the_default_matrix_adds_the_mbff_column() {
        let ids: Vec<String> = MatrixConfig::default()
            .experiments()
            .into_iter()
            .map(|e| e.id)
            .collect();
        assert_eq!(ids.len(), 24);
        for id in ["T-MBFF-5", "T-MBFF-50", "P-MBFF-10", "P-MBFF-200"] {
            assert!(ids.iter().any(|i| i == id), "{id}");
        }
        let e = MatrixConfig::default().find("P-MBFF-50").unwrap();
        assert_eq!(e.position_mode, limbact_control::PositionMode::MbTrajectory);
    }
}
