//! Refusing experiments that make no sense for the rig, before anything runs.

use crate::ExperimentRefused;
use limbact_experiments::reference::Reference;
use limbact_experiments::{ExperimentSpec, Setup};

/// Checks one experiment against the controller period and the actuator's limits; the error says
/// which limit and by how much.
pub fn check_experiment(spec: &ExperimentSpec, setup: &Setup) -> Result<(), ExperimentRefused> {
    let id = spec.id.clone();
    let period_s = setup.torque.period_s;
    if !(spec.duration_s.is_finite() && spec.duration_s > 0.0) {
        return Err(ExperimentRefused::Duration {
            id,
            duration_s: spec.duration_s,
        });
    }
    if setup.position.period_s != period_s {
        return Err(ExperimentRefused::Periods {
            id,
            torque_s: period_s,
            position_s: setup.position.period_s,
        });
    }
    let plant = &setup.plant;
    match spec.reference {
        Reference::Chirp(c) => {
            let nyquist_hz = 0.5 / period_s;
            if !(c.start_frequency_hz > 0.0 && c.end_frequency_hz > c.start_frequency_hz) {
                return Err(ExperimentRefused::ChirpFrequencies {
                    id,
                    start_hz: c.start_frequency_hz,
                    end_hz: c.end_frequency_hz,
                });
            }
            if c.end_frequency_hz >= nyquist_hz {
                return Err(ExperimentRefused::Nyquist {
                    id,
                    end_hz: c.end_frequency_hz,
                    nyquist_hz,
                    period_s,
                });
            }
            let max_torque_nm = plant.actuator.displacement_m3_per_rad
                * (plant.supply_pressure_pa - plant.tank_pressure_pa);
            if !(c.amplitude.is_finite() && c.amplitude.abs() <= max_torque_nm) {
                return Err(ExperimentRefused::Torque {
                    id,
                    amplitude_nm: c.amplitude,
                    max_torque_nm,
                });
            }
        }
        Reference::Step(s) => {
            let stroke_rad = plant.actuator.half_stroke_rad;
            if !(s.amplitude.is_finite() && s.amplitude != 0.0 && s.amplitude.abs() < stroke_rad) {
                return Err(ExperimentRefused::Stroke {
                    id,
                    amplitude_rad: s.amplitude,
                    stroke_rad,
                });
            }
            if !(s.start_s >= 0.0 && s.start_s < spec.duration_s) {
                return Err(ExperimentRefused::StepInstant {
                    id,
                    start_s: s.start_s,
                    duration_s: spec.duration_s,
                });
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use limbact_experiments::MatrixConfig;

    #[test]
    fn the_default_matrix_passes_and_nonsense_is_refused_with_the_limit() {
        let setup = Setup::default();
        for e in MatrixConfig::default().experiments() {
            check_experiment(&e, &setup).unwrap();
        }
        let nyquist = MatrixConfig {
            chirp_end_frequency_hz: 600.0,
            ..MatrixConfig::default()
        };
        let err = check_experiment(&nyquist.experiments()[0], &setup)
            .unwrap_err()
            .to_string();
        assert!(err.contains("Nyquist") && err.contains("500"), "{err}");
        let strong = MatrixConfig {
            chirp_amplitudes_nm: vec![1.0e6],
            ..MatrixConfig::default()
        };
        let err = check_experiment(&strong.experiments()[0], &setup)
            .unwrap_err()
            .to_string();
        assert!(err.contains("V_r·(P_S − P_T)"), "{err}");
        let far = MatrixConfig {
            step_amplitudes_rad: vec![3.0],
            ..MatrixConfig::default()
        };
        let step = far
            .experiments()
            .into_iter()
            .find(|e| e.id.starts_with("P-"))
            .unwrap();
        let err = check_experiment(&step, &setup).unwrap_err().to_string();
        assert!(err.contains("stroke"), "{err}");
    }
}
