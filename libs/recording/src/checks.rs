//! Refusing experiments that make no sense for the rig, before anything runs.

use limbact_experiments::reference::Reference;
use limbact_experiments::{ExperimentSpec, Setup};

/// Checks one experiment against the controller period and the actuator's limits; the error says
/// which limit and by how much.
pub fn check_experiment(spec: &ExperimentSpec, setup: &Setup) -> Result<(), String> {
    let id = &spec.id;
    let period_s = setup.torque.period_s;
    if !(spec.duration_s.is_finite() && spec.duration_s > 0.0) {
        return Err(format!(
            "{id}: duration {} s must be positive",
            spec.duration_s
        ));
    }
    if setup.position.period_s != period_s {
        return Err(format!(
            "{id}: torque and position controller periods differ ({period_s} s vs {} s)",
            setup.position.period_s
        ));
    }
    let plant = &setup.plant;
    match spec.reference {
        Reference::Chirp(c) => {
            let nyquist_hz = 0.5 / period_s;
            if !(c.start_frequency_hz > 0.0 && c.end_frequency_hz > c.start_frequency_hz) {
                return Err(format!(
                    "{id}: chirp must rise from a positive frequency; got {} → {} Hz",
                    c.start_frequency_hz, c.end_frequency_hz
                ));
            }
            if c.end_frequency_hz >= nyquist_hz {
                return Err(format!(
                    "{id}: chirp up to {} Hz is at or above the controller's Nyquist rate 1/(2T) = {nyquist_hz} Hz (T = {period_s} s)",
                    c.end_frequency_hz
                ));
            }
            let max_torque_nm = plant.actuator.displacement_m3_per_rad
                * (plant.supply_pressure_pa - plant.tank_pressure_pa);
            if !(c.amplitude.is_finite() && c.amplitude.abs() <= max_torque_nm) {
                return Err(format!(
                    "{id}: chirp amplitude {} N·m is beyond the actuator's torque V_r·(P_S − P_T) = {max_torque_nm:.1} N·m",
                    c.amplitude
                ));
            }
        }
        Reference::Step(s) => {
            let stroke_rad = plant.actuator.half_stroke_rad;
            if !(s.amplitude.is_finite() && s.amplitude != 0.0 && s.amplitude.abs() < stroke_rad) {
                return Err(format!("{id}: step of {} rad is zero or beyond the actuator's stroke ±S = ±{stroke_rad} rad", s.amplitude));
            }
            if !(s.start_s >= 0.0 && s.start_s < spec.duration_s) {
                return Err(format!(
                    "{id}: step instant {} s is outside the run (0 … {} s)",
                    s.start_s, spec.duration_s
                ));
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
        let err = check_experiment(&nyquist.experiments()[0], &setup).unwrap_err();
        assert!(err.contains("Nyquist") && err.contains("500"), "{err}");
        let strong = MatrixConfig {
            chirp_amplitudes_nm: vec![1.0e6],
            ..MatrixConfig::default()
        };
        let err = check_experiment(&strong.experiments()[0], &setup).unwrap_err();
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
        let err = check_experiment(&step, &setup).unwrap_err();
        assert!(err.contains("stroke"), "{err}");
    }
}
