//! Controllers of the Limbact elbow, discrete at the controller period T (1 ms by default), with no
//! DDS in them: [`pid`] (PI/PID with clamps and anti-windup), the SEHA torque PI and the model-based
//! controller of eqs. 17–19 ([`torque`], [`mb`]), and the position loops ([`position`]). Every loop
//! exposes its internal terms ([`LoopState`]) for recording.

pub mod cascade;
pub mod diagnostic;
pub mod feedback;
pub mod friction;
pub mod mb;
pub mod mb_feedforward;
pub mod mb_trajectory;
pub mod pid;
pub mod position;
pub mod torque;
pub mod trajectory;

pub use cascade::InnerLoopReports;
pub use diagnostic::{
    DiagnosticCommand, DiagnosticController, DiagnosticControllerParams, DiagnosticFamily,
    DiagnosticGains, FamilyGains,
};
pub use feedback::{JointFeedback, LoopState};
pub use friction::FrictionCompensation;
pub use mb::{MbModel, MbParams, MbTorqueController};
pub use mb_feedforward::{MbFeedforwardController, MbFeedforwardParams};
pub use mb_trajectory::{MbTrajectoryLoop, MbTrajectoryParams};
pub use pid::{AntiWindup, GainError, Pid, PidGains, PidTerms};
pub use position::{PositionCommand, PositionController, PositionControllerParams, PositionMode};
pub use torque::{TorqueController, TorqueControllerParams, TorqueMode};
pub use trajectory::{
    QuinticSegment, SetpointTrajectory, ShaperParams, TrajectoryHistory, TrajectoryLimits,
    TrajectoryPoint,
};

/// First-order low-pass (backward Euler) for velocity signals differenced from encoders.
#[derive(Debug, Clone)]
pub struct VelocityFilter {
    time_constant_s: f64,
    period_s: f64,
    state: Option<f64>,
}

impl VelocityFilter {
    pub fn new(time_constant_s: f64, period_s: f64) -> Self {
        Self {
            time_constant_s,
            period_s,
            state: None,
        }
    }
    pub fn set_time_constant(&mut self, time_constant_s: f64) {
        self.time_constant_s = time_constant_s;
    }
    pub fn reset(&mut self) {
        self.state = None;
    }
    pub fn update(&mut self, x: f64) -> f64 {
        let y = match self.state {
            None => x,
            Some(prev) => {
                (self.time_constant_s * prev + self.period_s * x)
                    / (self.time_constant_s + self.period_s)
            }
        };
        self.state = Some(y);
        y
    }
}
