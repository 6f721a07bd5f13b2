//! The safety layer, as plain logic (no DDS), used by the plant/driver input stage and by the
//! controllers. The decision behind it is `docs/decisions/0007-safe-state.md`.
//!
//! - [`ActuatorGuard`] sits next to the actuator: it alone decides what valve command is applied in a
//!   period. It applies the **safe state** (u = 0 V: for the underlapped valve near-zero ΔP, a free
//!   joint) unless it is active, no fault is latched, the e-stop is released and a fresh, valid
//!   command is present. It enforces the limits (valve command, torque, soft position limits,
//!   velocity, chamber pressure) and counts every hit and every dropped command.
//! - [`ReferenceGate`] sits in each controller: it follows a reference only while the reference is
//!   fresh, and after start, a reset, a timeout or an e-stop only once a fresh reference near the
//!   current state has arrived.

use limbact_param_doc::ParamDoc;
use serde::{Deserialize, Serialize};

/// Actuator-side limits and timeouts (parameter group `safety` of `plant_sim`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ParamDoc)]
#[serde(deny_unknown_fields, default)]
#[param(live)]
pub struct GuardParams {
    /// a command older than this (by its stamp, against the plant's clock, not counting the time
    /// the plant/driver itself was stalled) is not applied; the guard latches a timeout fault
    /// (safe state)
    #[param(unit = "s")]
    pub command_timeout_s: f64,
    /// a command stamped further than this in the future is dropped
    #[param(unit = "s")]
    pub future_stamp_tolerance_s: f64,
    /// |u| above this is out of range: the command is dropped, not clamped
    #[param(unit = "V")]
    pub valve_command_limit_v: f64,
    /// |V_r·ΔP| at or above this: commands that raise it further are replaced by the safe state
    #[param(unit = "N·m")]
    pub torque_limit_nm: f64,
    /// lower soft limit of q_act and q_load (inside the vane stroke and the patient's range of
    /// motion): beyond it, commands that move further out are replaced by the safe state
    #[param(unit = "rad")]
    pub position_min_rad: f64,
    /// upper soft limit of q_act and q_load, as position_min_rad
    #[param(unit = "rad")]
    pub position_max_rad: f64,
    /// |q̇| above this latches a fault (a runaway)
    #[param(unit = "rad/s")]
    pub velocity_limit_rad_s: f64,
    /// a chamber at or above this: commands that fill it further are replaced by the safe state
    #[param(unit = "Pa")]
    pub chamber_pressure_max_pa: f64,
}

impl Default for GuardParams {
    fn default() -> Self {
        Self {
            command_timeout_s: 0.02,
            future_stamp_tolerance_s: 0.005,
            valve_command_limit_v: 10.0,
            torque_limit_nm: 65.0,
            position_min_rad: -1.2,
            position_max_rad: 1.2,
            velocity_limit_rad_s: 10.0,
            chamber_pressure_max_pa: 6.9e6,
        }
    }
}

/// A `safety.*` parameter set the guard or the gate refuses; names the parameter(s).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SafetyParamError {
    #[error("safety.{name} must be finite and > 0, got {value}")]
    NotPositive { name: &'static str, value: f64 },
    #[error("safety.position_min_rad ({min}) must be below safety.position_max_rad ({max})")]
    PositionLimits { min: f64, max: f64 },
}

impl GuardParams {
    pub fn validate(&self) -> Result<(), SafetyParamError> {
        let pos = |name: &'static str, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(SafetyParamError::NotPositive { name, value })
            }
        };
        pos("command_timeout_s", self.command_timeout_s)?;
        pos("future_stamp_tolerance_s", self.future_stamp_tolerance_s)?;
        pos("valve_command_limit_v", self.valve_command_limit_v)?;
        pos("torque_limit_nm", self.torque_limit_nm)?;
        pos("velocity_limit_rad_s", self.velocity_limit_rad_s)?;
        pos("chamber_pressure_max_pa", self.chamber_pressure_max_pa)?;
        if !(self.position_min_rad.is_finite()
            && self.position_max_rad.is_finite()
            && self.position_min_rad < self.position_max_rad)
        {
            return Err(SafetyParamError::PositionLimits {
                min: self.position_min_rad,
                max: self.position_max_rad,
            });
        }
        Ok(())
    }
}

/// Why the safe state is latched.
#[derive(Debug, Clone, PartialEq)]
pub enum Fault {
    CommandTimeout { age_s: f64 },
    EStop,
    Velocity { rad_s: f64 },
}

impl std::fmt::Display for Fault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Fault::CommandTimeout { age_s } => write!(
                f,
                "command timeout: newest command {:.1} ms old",
                age_s * 1e3
            ),
            Fault::EStop => write!(f, "e-stop"),
            Fault::Velocity { rad_s } => write!(f, "velocity limit: {rad_s:.3} rad/s"),
        }
    }
}

/// Why the guard refuses to arm or to reset.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GuardRefusal {
    #[error("e-stop is pressed: release it, then reset")]
    EStopPressedArming,
    #[error("fault latched ({0}): reset first")]
    FaultLatched(Fault),
    #[error("e-stop is still pressed")]
    EStopPressedResetting,
}

/// Why a command was dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dropped {
    NotFinite,
    OutOfRange,
    /// stamped before the guard was armed, or older than the command timeout
    Stale,
    Future,
}

/// What the guard has counted since start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct GuardCounters {
    pub dropped_not_finite: u64,
    pub dropped_out_of_range: u64,
    pub dropped_stale: u64,
    pub dropped_future: u64,
    pub torque_limit_hits: u64,
    pub position_limit_hits: u64,
    pub pressure_limit_hits: u64,
    pub faults: u64,
    /// stalls of the actuator side itself (its loop ran late), excused from the command age
    pub own_stalls: u64,
    /// controlled stops of the command's sender ([`ActuatorGuard::end_of_commands`])
    pub controlled_stops: u64,
}

impl GuardCounters {
    pub fn dropped(&self) -> u64 {
        self.dropped_not_finite
            + self.dropped_out_of_range
            + self.dropped_stale
            + self.dropped_future
    }
    pub fn limit_hits(&self) -> u64 {
        self.torque_limit_hits + self.position_limit_hits + self.pressure_limit_hits
    }
}

/// Measured joint state the limits are checked on.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GuardInputs {
    pub torque_nm: f64,
    pub q_act_rad: f64,
    pub q_load_rad: f64,
    pub qd_act_rad_s: f64,
    pub qd_load_rad_s: f64,
    pub chamber_pressure_a_pa: f64,
    pub chamber_pressure_b_pa: f64,
}

/// The guard's decision for one period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Applied {
    pub u_v: f64,
    /// true when the safe state is applied (inactive, fault, e-stop or a limit)
    pub safe_state: bool,
    /// age of the command applied (or of the newest one), s
    pub command_age_s: Option<f64>,
}

/// Actuator-side guard.
#[derive(Debug, Clone)]
pub struct ActuatorGuard {
    params: GuardParams,
    active: bool,
    latched: Option<Fault>,
    estop_input: bool,
    armed_at_ns: Option<u64>,
    command: Option<(u64, f64)>,
    /// the stamp of the last command a sender marked as its last (a controlled stop): commands
    /// stamped up to it are stale
    stopped_at_ns: Option<u64>,
    counters: GuardCounters,
    /// recent intervals `[from, to)` (ns) in which the actuator side itself did not run
    own_stalls: std::collections::VecDeque<(u64, u64)>,
}

/// How many of the actuator side's own stalls the guard remembers (older ones are forgotten: a
/// command from before them is then judged by its full age, which is the safe direction).
const OWN_STALLS_KEPT: usize = 64;

fn age_s(now_ns: u64, stamp_ns: u64) -> f64 {
    (now_ns as f64 - stamp_ns as f64) * 1e-9
}

impl ActuatorGuard {
    /// Starts inactive (safe state).
    pub fn new(params: GuardParams) -> Self {
        Self {
            params,
            active: false,
            latched: None,
            estop_input: false,
            armed_at_ns: None,
            command: None,
            stopped_at_ns: None,
            counters: GuardCounters::default(),
            own_stalls: std::collections::VecDeque::new(),
        }
    }

    /// The actuator side itself did not run from `from_ns` to `to_ns` (its loop or its timer woke
    /// up late: the machine stalled the plant/driver, not only the controller). No state was
    /// published in that interval, so no controller could answer one: the interval does not count
    /// towards a command's age (decision 0010, "own stalls"). A controller that is really gone is
    /// still caught after `command_timeout_s` of the actuator side's *running* time.
    pub fn own_stall(&mut self, from_ns: u64, to_ns: u64) {
        if to_ns <= from_ns {
            return;
        }
        self.counters.own_stalls += 1;
        if self.own_stalls.len() == OWN_STALLS_KEPT {
            self.own_stalls.pop_front();
        }
        self.own_stalls.push_back((from_ns, to_ns));
    }

    /// Age (s) of a command stamped `stamp_ns` at `now_ns`, without the actuator side's own stalls.
    fn command_age_s(&self, now_ns: u64, stamp_ns: u64) -> f64 {
        let excused_ns: u64 = self
            .own_stalls
            .iter()
            .map(|&(from, to)| {
                let (a, b) = (from.max(stamp_ns), to.min(now_ns));
                b.saturating_sub(a)
            })
            .sum();
        age_s(now_ns, stamp_ns) - excused_ns as f64 * 1e-9
    }

    pub fn params(&self) -> &GuardParams {
        &self.params
    }

    pub fn set_params(&mut self, params: GuardParams) {
        self.params = params;
    }

    pub fn is_active(&self) -> bool {
        self.active
    }

    pub fn latched(&self) -> Option<&Fault> {
        self.latched.as_ref()
    }

    pub fn counters(&self) -> GuardCounters {
        self.counters
    }

    /// Arms the guard at `now_ns`: refused while a fault is latched or the e-stop is pressed. Only
    /// commands stamped at or after this instant are applied.
    pub fn activate(&mut self, now_ns: u64) -> Result<(), GuardRefusal> {
        if self.estop_input {
            return Err(GuardRefusal::EStopPressedArming);
        }
        if let Some(f) = &self.latched {
            return Err(GuardRefusal::FaultLatched(f.clone()));
        }
        self.active = true;
        self.armed_at_ns = Some(now_ns);
        self.command = None;
        Ok(())
    }

    /// Disarms: the safe state from the next period on.
    pub fn deactivate(&mut self) {
        self.active = false;
        self.command = None;
    }

    /// Clears a latched fault (the e-stop latch only once the e-stop is released). The guard stays
    /// inactive: arming is a separate, explicit step.
    pub fn reset(&mut self) -> Result<(), GuardRefusal> {
        if self.estop_input {
            return Err(GuardRefusal::EStopPressedResetting);
        }
        self.latched = None;
        self.active = false;
        self.command = None;
        Ok(())
    }

    /// The e-stop input (latched on `true`; `false` only allows a later reset).
    pub fn set_estop(&mut self, pressed: bool) {
        self.estop_input = pressed;
        if pressed {
            self.latch(Fault::EStop);
        }
    }

    fn latch(&mut self, f: Fault) {
        if self.latched.is_none() {
            self.counters.faults += 1;
            self.latched = Some(f);
        }
        self.active = false;
        self.command = None;
    }

    /// Offers a command stamped `stamp_ns` at time `now_ns`. Bad ones are dropped and counted.
    pub fn offer(&mut self, now_ns: u64, stamp_ns: u64, u_v: f64) -> Result<(), Dropped> {
        let reason = if !u_v.is_finite() {
            Some(Dropped::NotFinite)
        } else if u_v.abs() > self.params.valve_command_limit_v {
            Some(Dropped::OutOfRange)
        } else if stamp_ns as f64 > now_ns as f64 + self.params.future_stamp_tolerance_s * 1e9 {
            Some(Dropped::Future)
        } else if self.armed_at_ns.is_some_and(|a| stamp_ns < a)
            || self.stopped_at_ns.is_some_and(|t| stamp_ns <= t)
            || self.command_age_s(now_ns, stamp_ns) > self.params.command_timeout_s
        {
            Some(Dropped::Stale)
        } else {
            None
        };
        match reason {
            Some(r) => {
                match r {
                    Dropped::NotFinite => self.counters.dropped_not_finite += 1,
                    Dropped::OutOfRange => self.counters.dropped_out_of_range += 1,
                    Dropped::Stale => self.counters.dropped_stale += 1,
                    Dropped::Future => self.counters.dropped_future += 1,
                }
                Err(r)
            }
            None => {
                if self.command.is_none_or(|(s, _)| stamp_ns >= s) {
                    self.command = Some((stamp_ns, u_v));
                }
                Ok(())
            }
        }
    }

    /// The sender of the command stamped `stamp_ns` stopped cleanly and said so with that command
    /// (a controller's deactivate or shutdown, decision 0010): from now on the guard holds the safe
    /// state as before a first command (no command, no timeout, nothing latched) and stays armed;
    /// commands stamped up to `stamp_ns` still in flight are stale, and the next sender's
    /// commands are applied as they come. Only a command the guard accepted (valid and fresh) can
    /// end the commands: true when this one did.
    pub fn end_of_commands(&mut self, stamp_ns: u64) -> bool {
        if self.command.is_none_or(|(s, _)| s != stamp_ns) {
            return false;
        }
        self.command = None;
        self.stopped_at_ns = Some(stamp_ns);
        self.counters.controlled_stops += 1;
        true
    }

    /// The command to apply over the period starting at `now_ns`, given the measured state.
    pub fn applied(&mut self, now_ns: u64, x: &GuardInputs) -> Applied {
        let safe = |age| Applied {
            u_v: 0.0,
            safe_state: true,
            command_age_s: age,
        };
        let p = self.params.clone();
        let speed = x.qd_act_rad_s.abs().max(x.qd_load_rad_s.abs());
        if self.active && speed > p.velocity_limit_rad_s {
            self.latch(Fault::Velocity { rad_s: speed });
        }
        if !self.active || self.latched.is_some() {
            return safe(self.command.map(|(s, _)| age_s(now_ns, s)));
        }
        // armed but no command yet (e.g. the controller starts after the plant): safe state, no fault
        let Some((stamp, u)) = self.command else {
            return safe(None);
        };
        let age = age_s(now_ns, stamp);
        let running_age = self.command_age_s(now_ns, stamp);
        if running_age > p.command_timeout_s {
            self.latch(Fault::CommandTimeout { age_s: age });
            return safe(Some(age));
        }
        // directional limits: positive u raises P_A, lowers P_B, raises the torque, moves towards +q
        let outward =
            |value: f64, min: f64, max: f64| (value >= max && u > 0.0) || (value <= min && u < 0.0);
        let mut blocked = false;
        if outward(x.torque_nm, -p.torque_limit_nm, p.torque_limit_nm) {
            self.counters.torque_limit_hits += 1;
            blocked = true;
        }
        if outward(x.q_act_rad, p.position_min_rad, p.position_max_rad)
            || outward(x.q_load_rad, p.position_min_rad, p.position_max_rad)
        {
            self.counters.position_limit_hits += 1;
            blocked = true;
        }
        if (x.chamber_pressure_a_pa >= p.chamber_pressure_max_pa && u > 0.0)
            || (x.chamber_pressure_b_pa >= p.chamber_pressure_max_pa && u < 0.0)
        {
            self.counters.pressure_limit_hits += 1;
            blocked = true;
        }
        if blocked {
            return safe(Some(age));
        }
        Applied {
            u_v: u,
            safe_state: false,
            command_age_s: Some(age),
        }
    }
}

/// Controller-side gate on a reference (parameter group `safety` of each controller); the stop
/// categories of docs/decisions/0010-stop-categories.md.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ParamDoc)]
#[serde(deny_unknown_fields, default)]
#[param(live)]
pub struct GateParams {
    /// the reference timeout: a reference older than this (by its stamp, against the state's stamp)
    /// is late, and the controller holds (Stop 2) until a fresh one arrives
    #[param(unit = "s")]
    pub command_timeout_s: f64,
    /// arming and resuming: the first reference followed after start, reset, e-stop or a hold must be
    /// within this of the measured value (N·m for torque controllers, rad for position controllers)
    pub rearm_window: f64,
    /// torque loop in a hold: its last valid reference ramps to zero over this time, then the safe
    /// output (0 V) until a fresh reference resumes (the position loop holds its last valid
    /// reference and does not ramp)
    #[param(unit = "s")]
    pub hold_ramp_time_s: f64,
}

impl Default for GateParams {
    fn default() -> Self {
        Self {
            command_timeout_s: 0.1,
            rearm_window: 5.0,
            hold_ramp_time_s: 0.2,
        }
    }
}

impl GateParams {
    pub fn validate(&self) -> Result<(), SafetyParamError> {
        for (name, v) in [
            ("command_timeout_s", self.command_timeout_s),
            ("rearm_window", self.rearm_window),
            ("hold_ramp_time_s", self.hold_ramp_time_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(SafetyParamError::NotPositive { name, value: v });
            }
        }
        Ok(())
    }
}

/// What a controller does when its reference is late (Stop 2, controlled hold).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HoldBehaviour {
    /// position loop: keep controlling to the last valid reference
    KeepLastReference,
    /// torque loop: the last valid reference ramps linearly to zero over `hold_ramp_time_s`, then
    /// the safe output (0 V: ΔP ≈ 0, no torque) while the hold lasts
    RampToZero,
}

/// What the controller does this sample. Every decision is answered with a command stamped with the
/// state it was made for.
#[derive(Debug, Clone, PartialEq)]
pub enum GateDecision {
    /// follow the fresh reference
    Follow,
    /// Stop 2, controlled hold: keep controlling to `reference` (rate `rate` per second) instead of
    /// the late one; integrators stay; not latched, resumes by itself
    Hold {
        reference: f64,
        rate: f64,
        reason: String,
    },
    /// not armed (start, reset, e-stop, no reference yet): the safe output, integrators cleared
    Safe(String),
}

/// The gate's state, for `/diagnostics`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GateState {
    /// waiting for a reference within the re-arm window: safe output
    Disarmed,
    Following,
    /// holding since the state stamped `since_ns`
    Holding {
        since_ns: u64,
    },
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct HeldReference {
    since_ns: u64,
    /// the last valid reference when the hold began
    reference: f64,
}

#[derive(Debug, Clone)]
pub struct ReferenceGate {
    params: GateParams,
    behaviour: HoldBehaviour,
    armed: bool,
    estop: bool,
    /// references stamped before this are stale (set at reset)
    not_before_ns: u64,
    /// the last reference followed
    last_valid: Option<f64>,
    hold: Option<HeldReference>,
    holds: u64,
}

impl ReferenceGate {
    pub fn new(params: GateParams, behaviour: HoldBehaviour) -> Self {
        Self {
            params,
            behaviour,
            armed: false,
            estop: false,
            not_before_ns: 0,
            last_valid: None,
            hold: None,
            holds: 0,
        }
    }
    pub fn set_params(&mut self, params: GateParams) {
        self.params = params;
    }
    /// Armed: following or holding (the controller is in control).
    pub fn armed(&self) -> bool {
        self.armed
    }
    pub fn state(&self) -> GateState {
        match (self.armed, self.hold) {
            (false, _) => GateState::Disarmed,
            (true, None) => GateState::Following,
            (true, Some(h)) => GateState::Holding {
                since_ns: h.since_ns,
            },
        }
    }
    /// How many holds began since start.
    pub fn holds(&self) -> u64 {
        self.holds
    }
    pub fn set_estop(&mut self, pressed: bool) {
        self.estop = pressed;
        if pressed {
            self.disarm();
        }
    }
    fn disarm(&mut self) {
        self.armed = false;
        self.hold = None;
        self.last_valid = None;
    }
    /// Explicit reset at `now_ns`: disarmed; only references stamped from now on count.
    pub fn reset(&mut self, now_ns: u64) {
        self.disarm();
        self.not_before_ns = now_ns;
    }

    /// The held reference and its rate at `state_ns`; `None` once a torque ramp has ended.
    fn held(&self, h: HeldReference, state_ns: u64) -> Option<(f64, f64)> {
        match self.behaviour {
            HoldBehaviour::KeepLastReference => Some((h.reference, 0.0)),
            HoldBehaviour::RampToZero => {
                let ramp = self.params.hold_ramp_time_s;
                let left = 1.0 - age_s(state_ns, h.since_ns) / ramp;
                if left > 0.0 {
                    Some((h.reference * left, -h.reference / ramp))
                } else {
                    None
                }
            }
        }
    }

    fn hold(&mut self, state_ns: u64, reason: String) -> GateDecision {
        let Some(last) = self.last_valid else {
            self.disarm();
            return GateDecision::Safe(reason);
        };
        let h = *self.hold.get_or_insert_with(|| {
            self.holds += 1;
            HeldReference {
                since_ns: state_ns,
                reference: last,
            }
        });
        match self.held(h, state_ns) {
            Some((reference, rate)) => GateDecision::Hold {
                reference,
                rate,
                reason,
            },
            // still holding (armed, resumes by itself), at the safe output
            None => GateDecision::Safe(format!("hold, torque ramped to zero: {reason}")),
        }
    }

    /// Decides for the sample stamped `state_ns` with the newest reference (stamped `reference_ns`,
    /// `None` when none has arrived yet); `measured` is the controlled quantity.
    pub fn decide(
        &mut self,
        state_ns: u64,
        reference: Option<(u64, f64)>,
        measured: f64,
    ) -> GateDecision {
        if self.estop {
            self.disarm();
            return GateDecision::Safe("e-stop".into());
        }
        let Some((reference_ns, value)) = reference else {
            return if self.armed {
                self.hold(state_ns, "no reference".into())
            } else {
                GateDecision::Safe("no reference yet".into())
            };
        };
        if reference_ns < self.not_before_ns {
            return if self.armed {
                self.hold(state_ns, "reference from before the reset".into())
            } else {
                GateDecision::Safe("reference from before the reset".into())
            };
        }
        let age = age_s(state_ns, reference_ns);
        if age > self.params.command_timeout_s {
            let reason = format!(
                "reference late: {:.1} ms old (timeout {:.0} ms)",
                age * 1e3,
                self.params.command_timeout_s * 1e3
            );
            return if self.armed {
                self.hold(state_ns, reason)
            } else {
                GateDecision::Safe(reason)
            };
        }
        // a fresh reference: arm or resume only near the measured value, never jump to a far setpoint
        if !self.armed || self.hold.is_some() {
            if (value - measured).abs() > self.params.rearm_window {
                let reason = format!(
                    "waiting for a reference within {} of the measured {measured:.4} (got {value:.4})",
                    self.params.rearm_window
                );
                return if self.armed {
                    self.hold(state_ns, reason)
                } else {
                    GateDecision::Safe(reason)
                };
            }
            self.armed = true;
            self.hold = None;
        }
        self.last_valid = Some(value);
        GateDecision::Follow
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn armed() -> ActuatorGuard {
        let mut g = ActuatorGuard::new(GuardParams::default());
        g.activate(0).unwrap();
        g
    }

    #[test]
    fn inactive_means_safe_state() {
        let mut g = ActuatorGuard::new(GuardParams::default());
        g.offer(0, 0, 3.0).unwrap();
        assert_eq!(g.applied(0, &GuardInputs::default()).u_v, 0.0);
    }

    #[test]
    fn a_fresh_command_is_applied_and_a_stale_one_latches_a_timeout() {
        let mut g = armed();
        g.offer(MS, MS, 2.0).unwrap();
        assert_eq!(g.applied(MS, &GuardInputs::default()).u_v, 2.0);
        let a = g.applied(30 * MS, &GuardInputs::default());
        assert!(a.safe_state && a.u_v == 0.0);
        assert!(matches!(g.latched(), Some(Fault::CommandTimeout { .. })));
        // a new command does not re-arm: reset + activate are needed
        assert_eq!(g.offer(31 * MS, 31 * MS, 1.0), Ok(()));
        assert_eq!(g.applied(31 * MS, &GuardInputs::default()).u_v, 0.0);
        assert!(g.activate(32 * MS).is_err());
        g.reset().unwrap();
        g.activate(32 * MS).unwrap();
        // commands from before the re-arm are stale
        assert_eq!(g.offer(32 * MS, 31 * MS, 1.0), Err(Dropped::Stale));
        g.offer(33 * MS, 33 * MS, 1.0).unwrap();
        assert_eq!(g.applied(33 * MS, &GuardInputs::default()).u_v, 1.0);
    }

    #[test]
    fn a_controlled_stop_holds_the_safe_state_without_a_timeout_and_the_next_sender_is_applied() {
        let mut g = armed();
        g.offer(MS, MS, 2.0).unwrap();
        assert_eq!(g.applied(MS, &GuardInputs::default()).u_v, 2.0);
        // the controller's last command: 0 V, marked as its last
        g.offer(2 * MS, 2 * MS, 0.0).unwrap();
        assert!(g.end_of_commands(2 * MS));
        // long after the timeout: the safe state, nothing latched, still armed
        let a = g.applied(500 * MS, &GuardInputs::default());
        assert!(a.safe_state && a.u_v == 0.0);
        assert_eq!(g.latched(), None);
        assert!(g.is_active());
        assert_eq!(g.counters().controlled_stops, 1);
        assert_eq!(g.counters().faults, 0);
        // a command of the stopped sender still in flight is stale
        assert_eq!(g.offer(500 * MS, 2 * MS, 1.0), Err(Dropped::Stale));
        // a restarted controller's commands are applied (its own gate decides what it sends)
        g.offer(501 * MS, 501 * MS, 1.0).unwrap();
        assert_eq!(g.applied(501 * MS, &GuardInputs::default()).u_v, 1.0);
        // and a timeout after those latches as before
        g.applied(530 * MS, &GuardInputs::default());
        assert!(matches!(g.latched(), Some(Fault::CommandTimeout { .. })));
    }

    #[test]
    fn only_an_accepted_command_ends_the_commands() {
        let mut g = armed();
        g.offer(MS, MS, 2.0).unwrap();
        // a stop marker on a command that was dropped (stale) or never offered does nothing
        assert_eq!(g.offer(40 * MS, 2 * MS, 0.0), Err(Dropped::Stale));
        assert!(!g.end_of_commands(2 * MS));
        assert!(!g.end_of_commands(7 * MS));
        g.applied(40 * MS, &GuardInputs::default());
        assert!(matches!(g.latched(), Some(Fault::CommandTimeout { .. })));
    }

    #[test]
    fn the_actuator_sides_own_stall_does_not_age_a_command_but_a_dead_controller_still_latches() {
        // the plant ran at 1..2 ms, then stalled itself until 72 ms (the VM froze it, as seen in a
        // soak: 71.6 ms): the controller had no state to answer in that time
        let mut g = armed();
        g.offer(2 * MS, 2 * MS, 2.0).unwrap();
        assert_eq!(g.applied(2 * MS, &GuardInputs::default()).u_v, 2.0);
        g.own_stall(3 * MS, 72 * MS);
        let a = g.applied(72 * MS, &GuardInputs::default());
        assert_eq!((a.u_v, g.latched()), (2.0, None), "own stall excused");
        assert_eq!(
            a.command_age_s.map(|s| (s * 1e3).round()),
            Some(70.0),
            "raw age kept"
        );
        // the late answer to the pre-stall state is accepted, not dropped as stale
        assert_eq!(g.offer(73 * MS, 2 * MS, 2.0), Ok(()));
        assert_eq!(g.counters().own_stalls, 1);
        // but nothing fresh for more than the timeout of running time: latched
        assert_eq!(g.applied(80 * MS, &GuardInputs::default()).u_v, 2.0);
        let a = g.applied(93 * MS, &GuardInputs::default());
        assert!(
            a.safe_state,
            "22 ms of running time without a command: {a:?}"
        );
        assert!(matches!(g.latched(), Some(Fault::CommandTimeout { .. })));
    }

    #[test]
    fn without_an_own_stall_the_same_gap_latches() {
        let mut g = armed();
        g.offer(2 * MS, 2 * MS, 2.0).unwrap();
        g.applied(2 * MS, &GuardInputs::default());
        // a stall that ended before the command does not excuse anything either
        g.own_stall(0, MS);
        assert!(g.applied(72 * MS, &GuardInputs::default()).safe_state);
        assert!(matches!(g.latched(), Some(Fault::CommandTimeout { .. })));
    }

    #[test]
    fn bad_commands_are_dropped_and_counted() {
        let mut g = armed();
        assert_eq!(g.offer(MS, MS, f64::NAN), Err(Dropped::NotFinite));
        assert_eq!(g.offer(MS, MS, f64::INFINITY), Err(Dropped::NotFinite));
        assert_eq!(g.offer(MS, MS, 10.5), Err(Dropped::OutOfRange));
        assert_eq!(g.offer(MS, 100 * MS, 1.0), Err(Dropped::Future));
        assert_eq!(g.offer(100 * MS, MS, 1.0), Err(Dropped::Stale));
        assert_eq!(g.counters().dropped(), 5);
        assert_eq!(g.applied(MS, &GuardInputs::default()).u_v, 0.0);
    }

    #[test]
    fn estop_latches_until_released_and_reset() {
        let mut g = armed();
        g.offer(MS, MS, 2.0).unwrap();
        g.set_estop(true);
        assert_eq!(g.applied(MS, &GuardInputs::default()).u_v, 0.0);
        assert!(g.reset().is_err());
        g.set_estop(false);
        assert!(g.activate(2 * MS).is_err(), "still latched");
        g.reset().unwrap();
        g.activate(2 * MS).unwrap();
        g.offer(2 * MS, 2 * MS, 2.0).unwrap();
        assert_eq!(g.applied(2 * MS, &GuardInputs::default()).u_v, 2.0);
    }

    #[test]
    fn limits_block_only_the_outward_direction_and_are_counted() {
        let mut g = armed();
        let beyond = GuardInputs {
            torque_nm: 70.0,
            ..Default::default()
        };
        g.offer(MS, MS, 1.0).unwrap();
        assert_eq!(g.applied(MS, &beyond).u_v, 0.0);
        g.offer(MS, MS, -1.0).unwrap();
        assert_eq!(
            g.applied(MS, &beyond).u_v,
            -1.0,
            "reducing the torque is allowed"
        );
        let far = GuardInputs {
            q_load_rad: -1.3,
            ..Default::default()
        };
        g.offer(MS, MS, -1.0).unwrap();
        assert_eq!(g.applied(MS, &far).u_v, 0.0);
        let full = GuardInputs {
            chamber_pressure_a_pa: 6.95e6,
            ..Default::default()
        };
        g.offer(MS, MS, 1.0).unwrap();
        assert_eq!(g.applied(MS, &full).u_v, 0.0);
        assert_eq!(g.counters().limit_hits(), 3);
        let runaway = GuardInputs {
            qd_load_rad_s: 20.0,
            ..Default::default()
        };
        assert_eq!(g.applied(MS, &runaway).u_v, 0.0);
        assert!(matches!(g.latched(), Some(Fault::Velocity { .. })));
    }

    fn gate(behaviour: HoldBehaviour) -> ReferenceGate {
        ReferenceGate::new(
            GateParams {
                command_timeout_s: 0.1,
                rearm_window: 5.0,
                hold_ramp_time_s: 0.5,
            },
            behaviour,
        )
    }

    fn is_safe(d: &GateDecision) -> bool {
        matches!(d, GateDecision::Safe(_))
    }

    #[test]
    fn the_gate_arms_only_near_the_state_and_never_on_an_old_reference() {
        let mut g = gate(HoldBehaviour::RampToZero);
        assert!(
            is_safe(&g.decide(MS, None, 0.0)),
            "no reference yet: safe output"
        );
        assert!(
            is_safe(&g.decide(MS, Some((MS, 40.0)), 0.0)),
            "a far setpoint does not arm"
        );
        assert_eq!(
            g.decide(2 * MS, Some((2 * MS, 2.0)), 0.0),
            GateDecision::Follow
        );
        assert_eq!(
            g.decide(3 * MS, Some((3 * MS, 40.0)), 0.0),
            GateDecision::Follow,
            "armed: follows steps"
        );
        g.reset(50 * MS);
        assert!(!g.armed());
        assert!(
            is_safe(&g.decide(50 * MS, Some((45 * MS, 0.0)), 0.0)),
            "from before the reset"
        );
        assert_eq!(
            g.decide(51 * MS, Some((51 * MS, 0.0)), 0.0),
            GateDecision::Follow
        );
        g.set_estop(true);
        assert!(is_safe(&g.decide(52 * MS, Some((52 * MS, 0.0)), 0.0)));
        g.set_estop(false);
        assert!(
            is_safe(&g.decide(53 * MS, Some((40 * MS, 0.0)), 0.0)),
            "after an e-stop a late reference does not re-arm"
        );
        assert_eq!(
            g.decide(54 * MS, Some((54 * MS, 0.0)), 0.0),
            GateDecision::Follow
        );
    }

    #[test]
    fn a_short_gap_is_followed_through_and_a_long_one_holds_the_position_and_resumes() {
        let mut g = gate(HoldBehaviour::KeepLastReference);
        assert_eq!(g.decide(0, Some((0, 0.3)), 0.3), GateDecision::Follow);
        // a 50 ms gap in a 100 Hz stream: the newest reference is 50 ms old, still followed
        assert_eq!(g.decide(50 * MS, Some((0, 0.3)), 0.3), GateDecision::Follow);
        assert_eq!(g.holds(), 0);
        // past the timeout: hold the last valid reference, stay armed
        match g.decide(101 * MS, Some((0, 0.3)), 0.29) {
            GateDecision::Hold {
                reference, rate, ..
            } => assert_eq!((reference, rate), (0.3, 0.0)),
            d => panic!("expected a hold, got {d:?}"),
        }
        assert!(g.armed());
        assert_eq!(g.state(), GateState::Holding { since_ns: 101 * MS });
        match g.decide(900 * MS, Some((0, 0.3)), 0.3) {
            GateDecision::Hold { reference, .. } => {
                assert_eq!(reference, 0.3, "no ramp in the position loop")
            }
            d => panic!("expected a hold, got {d:?}"),
        }
        // a fresh reference near the measured value: resumes by itself, one hold counted
        assert_eq!(
            g.decide(1000 * MS, Some((1000 * MS, 0.31)), 0.3),
            GateDecision::Follow
        );
        assert_eq!(g.state(), GateState::Following);
        assert_eq!(g.holds(), 1);
    }

    #[test]
    fn the_torque_hold_ramps_the_last_reference_to_zero() {
        let mut g = gate(HoldBehaviour::RampToZero);
        assert_eq!(g.decide(0, Some((0, 20.0)), 19.0), GateDecision::Follow);
        let held =
            |g: &mut ReferenceGate, t_ms: u64| match g.decide(t_ms * MS, Some((0, 20.0)), 10.0) {
                GateDecision::Hold {
                    reference, rate, ..
                } => (reference, rate),
                d => panic!("expected a hold at {t_ms} ms, got {d:?}"),
            };
        assert_eq!(
            held(&mut g, 200),
            (20.0, -40.0),
            "the ramp starts at the last valid reference"
        );
        let (r, rate) = held(&mut g, 450);
        assert!((r - 10.0).abs() < 1e-9 && rate == -40.0, "{r} {rate}");
        assert!(
            is_safe(&g.decide(700 * MS, Some((0, 20.0)), 1.0)),
            "the safe output once the ramp has ended"
        );
        assert!(is_safe(&g.decide(5000 * MS, Some((0, 20.0)), 0.0)));
        assert!(g.armed(), "a hold is not latched");
        assert_eq!(g.state(), GateState::Holding { since_ns: 200 * MS });
        assert_eq!(
            g.decide(5001 * MS, Some((5001 * MS, 0.5)), 0.0),
            GateDecision::Follow
        );
    }

    #[test]
    fn a_hold_resumes_only_on_a_fresh_reference_within_the_rearm_window() {
        let mut g = gate(HoldBehaviour::RampToZero);
        assert_eq!(g.decide(0, Some((0, 2.0)), 2.0), GateDecision::Follow);
        assert!(matches!(
            g.decide(200 * MS, Some((0, 2.0)), 2.0),
            GateDecision::Hold { .. }
        ));
        // fresh but far from the measured torque: keeps holding (never a jump)
        assert!(matches!(
            g.decide(300 * MS, Some((300 * MS, 30.0)), 1.0),
            GateDecision::Hold { .. }
        ));
        assert_eq!(g.holds(), 1, "one hold, not one per sample");
        assert_eq!(
            g.decide(400 * MS, Some((400 * MS, 3.0)), 1.0),
            GateDecision::Follow
        );
        // a second gap is a second hold
        assert!(matches!(
            g.decide(600 * MS, Some((400 * MS, 3.0)), 1.0),
            GateDecision::Hold { .. }
        ));
        assert_eq!(g.holds(), 2);
        // a reset during a hold disarms: the safe output until a fresh, near reference
        g.reset(700 * MS);
        assert!(is_safe(&g.decide(700 * MS, Some((400 * MS, 3.0)), 1.0)));
        assert!(is_safe(&g.decide(700 * MS, None, 1.0)));
        assert_eq!(
            g.decide(701 * MS, Some((701 * MS, 1.0)), 1.0),
            GateDecision::Follow
        );
    }

    #[test]
    fn gate_parameters_are_checked() {
        assert!(GateParams::default().validate().is_ok());
        let bad = GateParams {
            hold_ramp_time_s: f64::NAN,
            ..Default::default()
        };
        assert!(bad
            .validate()
            .unwrap_err()
            .to_string()
            .contains("hold_ramp_time_s"));
    }
}
