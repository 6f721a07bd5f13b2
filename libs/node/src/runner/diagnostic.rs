//! The DDS side of the diagnostic controller ([`DiagnosticLaw`], issue 16): `joint_states`, both
//! chamber pressures, `interaction_torque` and `diagnostic_command` in; `valve_command` and
//! `~/state` (`limbact_interfaces/DiagnosticControllerState`) out. The rest (gate, e-stop, resets,
//! parameters, `/diagnostics`) is the controllers' runner.

use super::controller::{joints, stamped, ControllerIo, Event, Taken};
use super::local::PublishFailed;
use super::local::{LoopInput, LoopOutput};
use super::{LocalBus, RunnerError, Shell};
use crate::convert::{self, JointNames};
use crate::spec::values_as;
use crate::topics;
use limbact_control::diagnostic::DiagnosticCommand as Command;
use limbact_control::{DiagnosticControllerParams, LoopState, TrajectoryPoint};
use limbact_cores::controller::Law;
use limbact_cores::diagnostic::{DiagnosticInput, DiagnosticLaw};
use limbact_msgs::builtin_interfaces::Time;
use limbact_msgs::limbact_interfaces::{
    DiagnosticCommand, DiagnosticControllerState, InteractionTorque, ValveCommand,
};
use limbact_msgs::sensor_msgs::{FluidPressure, JointState};
use limbact_msgs::std_msgs::Header;
use limbact_ros::spec::ParamValues;
use std::convert::Infallible;

pub struct DiagnosticSubscriptions {
    joints: LoopInput<JointState>,
    pressure_a: LoopInput<FluidPressure>,
    pressure_b: LoopInput<FluidPressure>,
    interaction: LoopInput<InteractionTorque>,
    command: LoopInput<DiagnosticCommand>,
}

/// The command message as the outer law's command.
pub fn command_of(m: &DiagnosticCommand) -> Command {
    if !m.tracking {
        return Command::Transparent;
    }
    let point = |q, v, a| TrajectoryPoint {
        position_rad: q,
        velocity_rad_s: v,
        acceleration_rad_s2: a,
        jerk_rad_s3: 0.0,
    };
    Command::Track {
        now: point(m.position_rad, m.velocity_rad_s, m.acceleration_rad_s2),
        ahead: point(
            m.ahead_position_rad,
            m.ahead_velocity_rad_s,
            m.ahead_acceleration_rad_s2,
        ),
    }
}

/// The outer law's command as the message (position fields NaN while transparent).
pub fn command_message(c: &Command, header: Header) -> DiagnosticCommand {
    match c {
        Command::Transparent => DiagnosticCommand {
            header,
            tracking: false,
            position_rad: f64::NAN,
            velocity_rad_s: f64::NAN,
            acceleration_rad_s2: f64::NAN,
            ahead_position_rad: f64::NAN,
            ahead_velocity_rad_s: f64::NAN,
            ahead_acceleration_rad_s2: f64::NAN,
        },
        Command::Track { now, ahead } => DiagnosticCommand {
            header,
            tracking: true,
            position_rad: now.position_rad,
            velocity_rad_s: now.velocity_rad_s,
            acceleration_rad_s2: now.acceleration_rad_s2,
            ahead_position_rad: ahead.position_rad,
            ahead_velocity_rad_s: ahead.velocity_rad_s,
            ahead_acceleration_rad_s2: ahead.acceleration_rad_s2,
        },
    }
}

fn pressure(
    r: Taken<FluidPressure>,
    what: &'static str,
    slot: fn(f64) -> DiagnosticInput,
) -> Event<DiagnosticInput> {
    stamped(
        r,
        what,
        |m| m.header.stamp,
        |m| convert::pressure_pa(&m, what).map(slot),
    )
}

impl ControllerIo for DiagnosticLaw {
    const NAME: &'static str = "diagnostic_controller";
    const RESET_DONE: &'static str =
        "outer law, torque loop and filters cleared; waiting for a fresh command near the measured position";
    type Subscriptions = DiagnosticSubscriptions;
    type Publishers = LoopOutput<ValveCommand>;
    type State = DiagnosticControllerState;

    fn params_from(v: &ParamValues) -> Result<DiagnosticControllerParams, RunnerError> {
        Ok(values_as(v, &DiagnosticControllerParams::default())?)
    }
    fn build(p: DiagnosticControllerParams) -> Result<Self, RunnerError> {
        Ok(DiagnosticLaw::new(p)?)
    }
    fn subscribe(
        shell: &mut Shell,
        bus: &LocalBus,
    ) -> Result<DiagnosticSubscriptions, RunnerError> {
        let qos = shell.time_mode.control_input_qos();
        Ok(DiagnosticSubscriptions {
            joints: bus.subscription(&mut shell.node, topics::JOINT_STATES, qos)?,
            pressure_a: bus.subscription(&mut shell.node, topics::CHAMBER_A_PRESSURE, qos)?,
            pressure_b: bus.subscription(&mut shell.node, topics::CHAMBER_B_PRESSURE, qos)?,
            interaction: bus.subscription(&mut shell.node, topics::INTERACTION_TORQUE, qos)?,
            command: bus.subscription(&mut shell.node, topics::DIAGNOSTIC_COMMAND, qos)?,
        })
    }
    fn advertise(
        shell: &mut Shell,
        bus: &LocalBus,
    ) -> Result<LoopOutput<ValveCommand>, RunnerError> {
        let qos = shell.time_mode.stream_publisher_qos();
        bus.publisher(&mut shell.node, Self::NAME, topics::VALVE_COMMAND, qos)
    }
    async fn next(s: &DiagnosticSubscriptions, names: &JointNames) -> Event<DiagnosticInput> {
        const A: &str = "chamber_a/pressure";
        const B: &str = "chamber_b/pressure";
        tokio::select! {
            biased;
            r = s.joints.take() => joints(r, names, DiagnosticInput::Joints),
            r = s.pressure_a.take() => pressure(r, A, DiagnosticInput::PressureA),
            r = s.pressure_b.take() => pressure(r, B, DiagnosticInput::PressureB),
            r = s.interaction.take() => stamped(r, "interaction_torque", |m| m.header.stamp, |m| {
                Ok::<_, Infallible>(DiagnosticInput::Interaction(m.torque_nm))
            }),
            r = s.command.take() => stamped(r, "diagnostic_command", |m| m.header.stamp, |m| {
                Ok::<_, Infallible>(DiagnosticInput::Command(command_of(&m)))
            }),
        }
    }
    fn publish(
        p: &LoopOutput<ValveCommand>,
        header: Header,
        u_v: f64,
    ) -> Result<(), PublishFailed> {
        p.publish(ValveCommand { header, u_v })
    }
    fn state(&self, _loop_state: &LoopState, stamp: Time) -> DiagnosticControllerState {
        let t = self.terms();
        DiagnosticControllerState {
            header: Header::new(stamp, ""),
            family: self.mode_name().to_string(),
            tracking: t.tracking,
            torque_reference_nm: t.torque_reference_nm,
            compensation_nm: t.compensation_nm,
            interaction_term_nm: t.interaction_term_nm,
            feedback_nm: t.feedback_nm,
            velocity_estimate_rad_s: t.velocity_estimate_rad_s,
            acceleration_estimate_rad_s2: t.acceleration_estimate_rad_s2,
            valve_command_v: self.valve_command_v(),
        }
    }
}
