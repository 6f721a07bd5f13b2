//! The diagnostic controller's per-period behaviour (issue 16): [`DiagnosticLaw`] puts
//! `limbact_control::DiagnosticController` (transparent mode and position tracking on a family's
//! torque loop) behind the same [`ControllerCore`](crate::controller::ControllerCore) as the torque
//! and position controllers: the inbox that matches one period's inputs (state, both pressures, the
//! cuff's interaction torque, the outer law's command), the reference gate, the safe output,
//! re-answering a re-published period, live parameters and resets.
//!
//! The gate judges positions (rad), like the position controller's: while tracking, the command's
//! position against the measured q_load; while transparent the measured q_load itself (the subject
//! leads; there is no position error to judge). A controlled hold (Stop 2: command late) holds the
//! last judged position with the tracking law; the safe output is 0 V with the loops cleared.

use crate::controller::{InputRefused, Law};
use limbact_control::diagnostic::{
    DiagnosticCommand, DiagnosticController, DiagnosticControllerParams, DiagnosticTerms,
};
use limbact_control::{GainError, JointFeedback, LoopState, TrajectoryPoint};
use limbact_safety::HoldBehaviour;

/// Inputs of the diagnostic controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DiagnosticInput {
    Joints(JointFeedback),
    PressureA(f64),
    PressureB(f64),
    /// τ_int from the cuff sensor (`interaction_torque`), N·m
    Interaction(f64),
    /// the outer law's command of the period (`diagnostic_command`)
    Command(DiagnosticCommand),
}

/// The outer law and the family's torque loop.
pub struct DiagnosticLaw {
    controller: DiagnosticController,
    params: DiagnosticControllerParams,
    /// the terms and the valve command of the last period, for `~/state`
    terms: DiagnosticTerms,
    u_v: f64,
}

impl DiagnosticLaw {
    pub fn new(params: DiagnosticControllerParams) -> Result<Self, GainError> {
        params.validate()?;
        Ok(Self {
            controller: Self::build(&params)?,
            params,
            terms: DiagnosticTerms::default(),
            u_v: 0.0,
        })
    }
    fn build(p: &DiagnosticControllerParams) -> Result<DiagnosticController, GainError> {
        DiagnosticController::new(p.family, p.gains.family(p.family).clone(), p.loop_params())
    }
    pub fn params(&self) -> &DiagnosticControllerParams {
        &self.params
    }
    /// The outer law's terms of the last period.
    pub fn terms(&self) -> &DiagnosticTerms {
        &self.terms
    }
    /// The valve command of the last period (0 V when held safe), V.
    pub fn valve_command_v(&self) -> f64 {
        self.u_v
    }
}

/// (feedback with the period's pressures, interaction torque, command)
fn inputs_of(inputs: &[DiagnosticInput]) -> (JointFeedback, f64, DiagnosticCommand) {
    let mut fb = JointFeedback::default();
    let mut tau = 0.0;
    let mut cmd = DiagnosticCommand::Transparent;
    for i in inputs {
        match *i {
            DiagnosticInput::Joints(j) => {
                fb = JointFeedback {
                    chamber_pressure_a_pa: fb.chamber_pressure_a_pa,
                    chamber_pressure_b_pa: fb.chamber_pressure_b_pa,
                    ..j
                }
            }
            DiagnosticInput::PressureA(p) => fb.chamber_pressure_a_pa = p,
            DiagnosticInput::PressureB(p) => fb.chamber_pressure_b_pa = p,
            DiagnosticInput::Interaction(t) => tau = t,
            DiagnosticInput::Command(c) => cmd = c,
        }
    }
    (fb, tau, cmd)
}

fn finite_point(what: &'static str, p: &TrajectoryPoint) -> Result<(), InputRefused> {
    for v in [p.position_rad, p.velocity_rad_s, p.acceleration_rad_s2] {
        if !v.is_finite() {
            return Err(InputRefused {
                input: what,
                value: v,
            });
        }
    }
    Ok(())
}

impl Law for DiagnosticLaw {
    type Input = DiagnosticInput;
    type Output = f64;
    type Params = DiagnosticControllerParams;
    const SLOTS: usize = 5;
    const JOINTS: usize = 0;
    const REFERENCE: usize = 4;
    const HOLD: HoldBehaviour = HoldBehaviour::KeepLastReference;

    fn slot(input: &DiagnosticInput) -> usize {
        match input {
            DiagnosticInput::Joints(_) => 0,
            DiagnosticInput::PressureA(_) => 1,
            DiagnosticInput::PressureB(_) => 2,
            DiagnosticInput::Interaction(_) => 3,
            DiagnosticInput::Command(_) => 4,
        }
    }
    fn check(input: &DiagnosticInput) -> Result<(), InputRefused> {
        match *input {
            DiagnosticInput::Interaction(t) if !t.is_finite() => Err(InputRefused {
                input: "interaction_torque",
                value: t,
            }),
            DiagnosticInput::Command(DiagnosticCommand::Track { now, ahead }) => {
                finite_point("diagnostic_command", &now)
                    .and_then(|()| finite_point("diagnostic_command ahead", &ahead))
            }
            _ => Ok(()),
        }
    }
    fn gate_view(inputs: &[DiagnosticInput]) -> (f64, f64) {
        let (fb, _, cmd) = inputs_of(inputs);
        match cmd {
            DiagnosticCommand::Transparent => (fb.q_load_rad, fb.q_load_rad),
            DiagnosticCommand::Track { now, .. } => (now.position_rad, fb.q_load_rad),
        }
    }
    fn update(&mut self, inputs: &[DiagnosticInput]) -> (f64, LoopState) {
        let (fb, tau, cmd) = inputs_of(inputs);
        let (u, state, terms) = self.controller.update(cmd, &fb, tau);
        self.terms = terms;
        self.u_v = u;
        (u, state)
    }
    fn update_to(
        &mut self,
        inputs: &[DiagnosticInput],
        reference: f64,
        rate: f64,
    ) -> (f64, LoopState) {
        // Stop 2: hold the last judged position with the tracking law
        let (fb, tau, _) = inputs_of(inputs);
        let held = TrajectoryPoint {
            position_rad: reference,
            velocity_rad_s: rate,
            acceleration_rad_s2: 0.0,
            jerk_rad_s3: 0.0,
        };
        let cmd = DiagnosticCommand::Track {
            now: held,
            ahead: held,
        };
        let (u, state, terms) = self.controller.update(cmd, &fb, tau);
        self.terms = terms;
        self.u_v = u;
        (u, state)
    }
    fn held(&self, inputs: &[DiagnosticInput]) -> (f64, LoopState) {
        let (fb, _, _) = inputs_of(inputs);
        let state = LoopState {
            feedback: fb.q_load_rad,
            ..Default::default()
        };
        (0.0, state)
    }
    fn reset(&mut self) {
        self.controller.reset();
        self.terms = DiagnosticTerms::default();
        self.u_v = 0.0;
    }
    fn set_params(&mut self, params: DiagnosticControllerParams) -> Result<(), GainError> {
        params.validate()?;
        if params != self.params {
            self.controller = Self::build(&params)?;
            self.params = params;
            self.terms = DiagnosticTerms::default();
        }
        Ok(())
    }
    fn mode_name(&self) -> &'static str {
        self.params.family.name()
    }
}

pub type DiagnosticControllerCore = crate::controller::ControllerCore<DiagnosticLaw>;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::ControllerCore;
    use crate::Pacing;
    use limbact_control::DiagnosticFamily;
    use limbact_safety::GateParams;

    const MS: u64 = 1_000_000;

    fn core() -> DiagnosticControllerCore {
        ControllerCore::new(
            DiagnosticLaw::new(DiagnosticControllerParams::default()).unwrap(),
            GateParams {
                rearm_window: 0.02,
                ..GateParams::default()
            },
            Pacing::Lockstep,
        )
    }

    fn period(
        c: &mut DiagnosticControllerCore,
        k: u64,
        tau: f64,
        cmd: DiagnosticCommand,
    ) -> Option<f64> {
        let t = k * MS;
        assert_eq!(c.input(t, DiagnosticInput::PressureA(1e5)), None);
        assert_eq!(c.input(t, DiagnosticInput::PressureB(1e5)), None);
        assert_eq!(c.input(t, DiagnosticInput::Interaction(tau)), None);
        assert_eq!(
            c.input(t, DiagnosticInput::Joints(JointFeedback::default())),
            None,
            "no command of period {k} yet"
        );
        c.input(t, DiagnosticInput::Command(cmd)).map(|a| a.output)
    }

    #[test]
    fn a_period_is_answered_once_every_input_is_in_and_equals_the_bare_controller() {
        let mut c = core();
        let p = DiagnosticControllerParams::default();
        let mut bare =
            DiagnosticController::new(DiagnosticFamily::Mb, p.gains.mb.clone(), p.loop_params())
                .unwrap();
        let fb = JointFeedback {
            chamber_pressure_a_pa: 1e5,
            chamber_pressure_b_pa: 1e5,
            ..Default::default()
        };
        for k in 0..5 {
            let u = period(&mut c, k, 0.3, DiagnosticCommand::Transparent).expect("answered");
            let (expected, _, _) = bare.update(DiagnosticCommand::Transparent, &fb, 0.3);
            assert_eq!(u.to_bits(), expected.to_bits(), "period {k}");
            assert!(u != 0.0, "the interaction torque moves the valve");
        }
        assert_eq!(c.mode_name(), "mb");
    }

    #[test]
    fn a_tracking_command_far_from_the_load_is_refused_by_the_gate_with_the_safe_output() {
        let mut c = core();
        let far = TrajectoryPoint {
            position_rad: 0.5,
            velocity_rad_s: 0.0,
            acceleration_rad_s2: 0.0,
            jerk_rad_s3: 0.0,
        };
        let u = period(
            &mut c,
            0,
            0.0,
            DiagnosticCommand::Track {
                now: far,
                ahead: far,
            },
        );
        assert_eq!(u, Some(0.0));
        assert!(!c.armed());
        // a transparent command arms it (the subject leads)
        assert!(period(&mut c, 1, 0.3, DiagnosticCommand::Transparent).unwrap() != 0.0);
        assert!(c.armed());
    }

    #[test]
    fn non_finite_commands_and_torques_are_dropped() {
        let mut c = core();
        let nan = TrajectoryPoint {
            position_rad: f64::NAN,
            velocity_rad_s: 0.0,
            acceleration_rad_s2: 0.0,
            jerk_rad_s3: 0.0,
        };
        assert_eq!(
            c.input(
                0,
                DiagnosticInput::Command(DiagnosticCommand::Track {
                    now: nan,
                    ahead: nan
                })
            ),
            None
        );
        assert_eq!(
            c.input(0, DiagnosticInput::Interaction(f64::INFINITY)),
            None
        );
        assert_eq!(c.dropped(), 2);
    }

    #[test]
    fn a_family_change_takes_effect_at_the_next_sample() {
        let mut c = core();
        let p = DiagnosticControllerParams {
            family: DiagnosticFamily::Seha,
            ..Default::default()
        };
        c.set_params(p, GateParams::default()).unwrap();
        assert_eq!(c.mode_name(), "seha");
        let mut bad = DiagnosticControllerParams::default();
        bad.gains.mb.tracking.lead_s = 1.0;
        assert!(c.set_params(bad, GateParams::default()).is_err());
        assert_eq!(c.mode_name(), "seha", "a refused set changes nothing");
    }
}
