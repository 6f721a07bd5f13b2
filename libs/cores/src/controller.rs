//! A controller node's per-period behaviour, shared by the torque and the position controller: the
//! inbox that matches one period's inputs, the reference gate (limbact_safety), the safe output,
//! re-answering a period the plant re-published, live parameters from the next sample on, resets
//! and `/diagnostics`. What differs between the two is the [`Law`].

use crate::inbox::{Inbox, LOCKSTEP_DEPTH};
use crate::{InvalidStamp, Level, Log, Pacing, Report, StampNs};
use limbact_control::{
    GainError, InnerLoopReports, JointFeedback, LoopState, PositionCommand, PositionController,
    PositionControllerParams, PositionMode, TorqueController, TorqueControllerParams, TorqueMode,
};
use limbact_safety::{GateDecision, GateParams, GateState, HoldBehaviour, ReferenceGate};

/// The control law behind a [`ControllerCore`].
pub trait Law {
    /// one input sample (its slot is [`Law::slot`])
    type Input: Clone + std::fmt::Debug;
    /// what is sent for a period
    type Output: Clone + Copy + PartialEq + std::fmt::Debug;
    type Params;
    /// number of inbox slots
    const SLOTS: usize;
    /// the slot of `joint_states`: in realtime a fresh one triggers an answer
    const JOINTS: usize;
    /// the slot of the reference the gate judges
    const REFERENCE: usize;
    /// what the loop does in a controlled hold (decision 0010)
    const HOLD: HoldBehaviour;
    fn slot(input: &Self::Input) -> usize;
    /// Refuses an input that must not reach the law (a non-finite reference).
    fn check(input: &Self::Input) -> Result<(), InputRefused>;
    /// (reference, measured value) the gate compares, from the period's inputs in slot order.
    fn gate_view(inputs: &[Self::Input]) -> (f64, f64);
    fn update(&mut self, inputs: &[Self::Input]) -> (Self::Output, LoopState);
    /// [`Law::update`] with the held `reference` (and its rate) instead of the period's reference.
    fn update_to(
        &mut self,
        inputs: &[Self::Input],
        reference: f64,
        rate: f64,
    ) -> (Self::Output, LoopState);
    /// The safe output and the loop state shown while holding.
    fn held(&self, inputs: &[Self::Input]) -> (Self::Output, LoopState);
    fn reset(&mut self);
    fn set_params(&mut self, params: Self::Params) -> Result<(), GainError>;
    /// the mode's parameter spelling (a constant, looked up once per change, not per sample)
    fn mode_name(&self) -> &'static str;

    /// An input that is not one of the period's inbox slots (the torque loop's answer, for the
    /// position loop's anti-windup across the cascade): taken by the law, true when it was.
    fn side_input(&mut self, _stamp_ns: StampNs, _input: &Self::Input) -> bool {
        false
    }
    /// Every state (`joint_states`) before it is put in the inbox; a log line to warn with.
    fn state_received(&mut self, _stamp_ns: StampNs) -> Option<String> {
        None
    }
    /// Lockstep: whether the period stamped `stamp_ns` may be answered now.
    fn may_answer(&self, _stamp_ns: StampNs) -> bool {
        true
    }
    /// The period stamped `stamp_ns` was answered with `output` (not called for a re-answer).
    fn sent(&mut self, _stamp_ns: StampNs, _output: &Self::Output) {}
    /// `~/reset` beyond [`Law::reset`] (which the safe output and the e-stop also call).
    fn reset_request(&mut self) {}
    /// More `/diagnostics` values of the law.
    fn report_values(&self) -> Vec<(&'static str, String)> {
        Vec::new()
    }
}

/// What a controller sends for a period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Answer<O> {
    /// the stamp of the state it answers
    pub stamp_ns: StampNs,
    pub output: O,
    /// the loop state for `~/state`; `None` when this re-sends the answer to a re-published period
    pub state: Option<LoopState>,
    pub mode: &'static str,
}

#[derive(Debug, Default, Clone)]
struct Stats {
    samples: u64,
    dropped: u64,
    /// inputs whose stamp is not a time: refused, counted, never read as t = 0
    invalid_stamps: u64,
    last_error: String,
}

/// The per-period core of a controller node.
pub struct ControllerCore<L: Law> {
    law: L,
    gate: ReferenceGate,
    pacing: Pacing,
    inbox: Inbox<L::Input>,
    last_answer: Option<(StampNs, L::Output)>,
    hold_reason: String,
    stats: Stats,
    logs: Vec<Log>,
}

impl<L: Law> ControllerCore<L> {
    pub fn new(law: L, gate: GateParams, pacing: Pacing) -> Self {
        Self {
            law,
            gate: ReferenceGate::new(gate, L::HOLD),
            pacing,
            inbox: match pacing {
                // by stamp: an input sent ahead for a later period waits for it (decision 0016)
                Pacing::Lockstep => Inbox::with_depth(L::SLOTS, LOCKSTEP_DEPTH),
                Pacing::Realtime => Inbox::new(L::SLOTS),
            },
            last_answer: None,
            hold_reason: "not armed yet".into(),
            stats: Stats::default(),
            logs: Vec::new(),
        }
    }

    pub fn law(&self) -> &L {
        &self.law
    }
    pub fn armed(&self) -> bool {
        self.gate.armed()
    }
    pub fn mode_name(&self) -> &'static str {
        self.law.mode_name()
    }
    pub fn samples(&self) -> u64 {
        self.stats.samples
    }
    pub fn dropped(&self) -> u64 {
        self.stats.dropped
    }
    pub fn take_logs(&mut self) -> Vec<Log> {
        std::mem::take(&mut self.logs)
    }

    /// An input as it came off the wire: one whose stamp is not a time is refused and counted
    /// (never read as t = 0, which would match period 0).
    pub fn input_stamped(
        &mut self,
        stamp: Result<StampNs, InvalidStamp>,
        input: L::Input,
    ) -> Option<Answer<L::Output>> {
        match stamp {
            Ok(t) => self.input(t, input),
            Err(e) => {
                self.stats.invalid_stamps += 1;
                self.refuse(format!("{input:?} refused: {e}"));
                None
            }
        }
    }

    /// An input stamped `stamp_ns`; returns what to send when a period is ready.
    pub fn input(&mut self, stamp_ns: StampNs, input: L::Input) -> Option<Answer<L::Output>> {
        if let Err(e) = L::check(&input) {
            self.refuse(e.to_string());
            return None;
        }
        let slot = if self.law.side_input(stamp_ns, &input) {
            None
        } else {
            Some(L::slot(&input))
        };
        if let Some(slot) = slot {
            if slot == L::JOINTS {
                if let Some(warning) = self.law.state_received(stamp_ns) {
                    self.logs.push(Log::Warn(warning));
                }
            }
            self.inbox.put(slot, stamp_ns, input);
        }
        let slot = slot.unwrap_or(usize::MAX);
        if let Some((t, out)) = self.last_answer {
            if slot == L::JOINTS && t == stamp_ns {
                // the plant re-published a period already answered: send the same again, once per
                // re-published state, whatever else has arrived since (a reference sent ahead for
                // the next period must not keep this one from being answered)
                return Some(Answer {
                    stamp_ns: t,
                    output: out,
                    state: None,
                    mode: self.law.mode_name(),
                });
            }
        }
        let (ready, inputs, reference_ns) = match self.pacing {
            Pacing::Lockstep => {
                // the period this input may complete: its own, or for a side input the newest
                // state's; every slot must hold an input stamped with it (one sent ahead for a
                // later period is not used for this one, decision 0016)
                let candidate = if slot == usize::MAX {
                    self.inbox.get(L::JOINTS).map(|(t, _)| *t)?
                } else {
                    stamp_ns
                };
                if self.last_answer.is_some_and(|(t, _)| t >= candidate) {
                    return None; // answered already (re-answers come with the re-published state)
                }
                if !self.law.may_answer(candidate) {
                    return None;
                }
                (candidate, self.inbox.values_at(candidate)?, Some(candidate))
            }
            // realtime: every state is answered, before the first reference too (with the safe
            // output), so the plant's command timeout means a controller is gone (decision 0010)
            Pacing::Realtime if slot == L::JOINTS && self.inbox.complete_except(L::REFERENCE) => {
                if self.last_answer.is_some_and(|(t, _)| t == stamp_ns) {
                    return None;
                }
                // perhaps no reference yet
                let reference_ns = self.inbox.get(L::REFERENCE).map(|(t, _)| *t);
                (stamp_ns, self.inbox.present_values(), reference_ns)
            }
            Pacing::Realtime => return None,
        };
        let (reference, measured) = L::gate_view(&inputs);
        let decision = self
            .gate
            .decide(ready, reference_ns.map(|t| (t, reference)), measured);
        let (output, state) = match decision {
            GateDecision::Follow => self.law.update(&inputs),
            // Stop 2: keep controlling, to the held reference
            GateDecision::Hold {
                reference,
                rate,
                reason,
            } => {
                self.hold_reason = reason;
                self.law.update_to(&inputs, reference, rate)
            }
            GateDecision::Safe(reason) => {
                // the safe output, integrators cleared
                self.law.reset();
                self.hold_reason = reason;
                self.law.held(&inputs)
            }
        };
        self.law.sent(ready, &output);
        self.last_answer = Some((ready, output));
        if self.pacing == Pacing::Lockstep {
            self.inbox.drop_before(ready);
        }
        self.stats.samples += 1;
        Some(Answer {
            stamp_ns: ready,
            output,
            state: Some(state),
            mode: self.law.mode_name(),
        })
    }

    /// A message that could not be read or was refused: counted for `/diagnostics`.
    pub fn refuse(&mut self, what: String) {
        self.stats.dropped += 1;
        self.stats.last_error = what;
    }

    /// A publish that failed.
    pub fn publish_failed(&mut self, what: String) {
        self.stats.last_error = what;
    }

    /// The latched e-stop: safe output until released, reset and a fresh reference.
    pub fn set_estop(&mut self, pressed: bool) {
        self.gate.set_estop(pressed);
        if pressed {
            self.law.reset();
            self.logs.push(Log::Error(
                "e-stop pressed: safe output until released, reset and a fresh reference".into(),
            ));
        }
    }

    /// New validated parameters: in force from the next sample.
    pub fn set_params(&mut self, params: L::Params, gate: GateParams) -> Result<(), GainError> {
        self.gate.set_params(gate);
        self.law.set_params(params)
    }

    /// `~/reset`: integrators and filters cleared, the inbox emptied (inputs sent ahead for later
    /// periods included); only references stamped from the newest state on re-arm the gate.
    pub fn reset(&mut self) {
        self.law.reset();
        self.law.reset_request();
        let now = self.inbox.get(L::JOINTS).map_or(0, |(t, _)| *t);
        self.gate.reset(now);
        self.inbox.clear();
        self.last_answer = None;
    }

    /// The last answer before the controller stops answering (deactivate, shutdown, SIGINT or
    /// SIGTERM; a controlled stop, decision 0010): the safe output (0 V, or 0 N·m from the
    /// cascade) stamped with the newest state received (`fallback_ns` before any), integrators
    /// cleared; the core is then reset as by `~/reset`, so that a later activate starts disarmed.
    pub fn stop_answer(&mut self, fallback_ns: StampNs) -> Answer<L::Output> {
        let stamp_ns = self
            .inbox
            .get(L::JOINTS)
            .map(|(t, _)| *t)
            .into_iter()
            .chain(self.last_answer.map(|(t, _)| t))
            .max()
            .unwrap_or(fallback_ns);
        self.law.reset();
        let (output, state) = self.law.held(&self.inbox.present_values());
        self.hold_reason = "stopped (controlled stop)".into();
        self.reset();
        Answer {
            stamp_ns,
            output,
            state: Some(state),
            mode: self.law.mode_name(),
        }
    }

    /// The `/diagnostics` status.
    pub fn report(&self) -> Report {
        let mode = self.law.mode_name();
        let holding = matches!(self.gate.state(), GateState::Holding { .. });
        let (level, message) = if !self.gate.armed() {
            (Level::Warn, format!("safe output: {}", self.hold_reason))
        } else if holding {
            let what = match L::HOLD {
                HoldBehaviour::RampToZero => "torque reference ramping to zero",
                HoldBehaviour::KeepLastReference => "on the last valid position reference",
            };
            (
                Level::Warn,
                format!("controlled hold (Stop 2), {what}: {}", self.hold_reason),
            )
        } else if self.stats.dropped > 0 {
            (
                Level::Warn,
                format!("mode {mode}, {} dropped messages", self.stats.dropped),
            )
        } else {
            (Level::Ok, format!("mode {mode}, following"))
        };
        let report = Report::new(level, "loop", message)
            .value("armed", self.gate.armed())
            .value("holding", holding)
            .value("holds", self.gate.holds())
            .value("last_fault", &self.hold_reason)
            .value("samples", self.stats.samples)
            .value("dropped_messages", self.stats.dropped)
            .value("dropped_invalid_stamp", self.stats.invalid_stamps)
            .value("last_error", &self.stats.last_error);
        self.law
            .report_values()
            .into_iter()
            .fold(report, |r, (k, v)| r.value(k, v))
    }
}

/// An input the core refuses before it reaches the law; names the input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{input} {value} dropped")]
pub struct InputRefused {
    pub input: &'static str,
    pub value: f64,
}

fn finite(input: &'static str, value: f64) -> Result<(), InputRefused> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(InputRefused { input, value })
    }
}

/// The torque controller's reference gate by default (N·m).
pub fn torque_gate_defaults() -> GateParams {
    GateParams {
        rearm_window: 5.0,
        ..GateParams::default()
    }
}

/// The position controller's reference gate by default (rad).
pub fn position_gate_defaults() -> GateParams {
    GateParams {
        rearm_window: 0.02,
        ..GateParams::default()
    }
}

/// The parameter spelling of a torque mode.
pub fn torque_mode_name(m: TorqueMode) -> &'static str {
    match m {
        TorqueMode::SehaPi => "seha_pi",
        TorqueMode::Mb => "mb",
        TorqueMode::MbFeedforward => "mb_feedforward",
    }
}

/// The parameter spelling of a position mode.
pub fn position_mode_name(m: PositionMode) -> &'static str {
    match m {
        PositionMode::SehaPi => "seha_pi",
        PositionMode::SehaCascade => "seha_cascade",
        PositionMode::MbCascade => "mb_cascade",
        PositionMode::MbTrajectory => "mb_trajectory",
    }
}

/// V_r of the model the running MB mode inverts, m³/rad.
fn mb_displacement_m3_per_rad(c: &TorqueController) -> f64 {
    let p = c.params();
    match c.mode() {
        TorqueMode::MbFeedforward => p.mb_feedforward.model.displacement_m3_per_rad,
        _ => p.mb.model.displacement_m3_per_rad,
    }
}

/// The loop state of a torque controller that holds its safe output (0 V, integrators cleared)
/// for `torque_reference_nm`, in the units its mode reports ([`TorqueController::update`]): N·m
/// for `seha_pi`, the pressure difference (Pa) for the MB modes.
pub fn torque_hold_loop_state(
    c: &TorqueController,
    torque_reference_nm: f64,
    fb: &JointFeedback,
) -> LoopState {
    let (reference, feedback) = match c.mode() {
        TorqueMode::SehaPi => (torque_reference_nm, fb.torque_spring_nm),
        TorqueMode::Mb | TorqueMode::MbFeedforward => (
            torque_reference_nm / mb_displacement_m3_per_rad(c),
            fb.chamber_pressure_a_pa - fb.chamber_pressure_b_pa,
        ),
    };
    LoopState {
        reference,
        feedback,
        error: reference - feedback,
        ..Default::default()
    }
}

/// Inputs of the torque controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TorqueInput {
    Joints(JointFeedback),
    PressureA(f64),
    PressureB(f64),
    Reference { torque_nm: f64, rate_nm_s: f64 },
}

/// The torque loop: SEHA PI or the MB controller.
pub struct TorqueLaw(pub TorqueController);

impl TorqueLaw {
    pub fn new(params: TorqueControllerParams) -> Result<Self, GainError> {
        TorqueController::new(params).map(Self)
    }
}

/// (joint feedback with the period's pressures, torque reference, rate)
fn torque_inputs(inputs: &[TorqueInput]) -> (JointFeedback, f64, f64) {
    let mut fb = JointFeedback::default();
    let (mut r, mut rate) = (0.0, 0.0);
    for i in inputs {
        match *i {
            TorqueInput::Joints(j) => {
                fb = JointFeedback {
                    chamber_pressure_a_pa: fb.chamber_pressure_a_pa,
                    chamber_pressure_b_pa: fb.chamber_pressure_b_pa,
                    ..j
                }
            }
            TorqueInput::PressureA(p) => fb.chamber_pressure_a_pa = p,
            TorqueInput::PressureB(p) => fb.chamber_pressure_b_pa = p,
            TorqueInput::Reference {
                torque_nm,
                rate_nm_s,
            } => (r, rate) = (torque_nm, rate_nm_s),
        }
    }
    (fb, r, rate)
}

impl Law for TorqueLaw {
    type Input = TorqueInput;
    type Output = f64;
    type Params = TorqueControllerParams;
    const SLOTS: usize = 4;
    const JOINTS: usize = 0;
    const REFERENCE: usize = 3;
    const HOLD: HoldBehaviour = HoldBehaviour::RampToZero;

    fn slot(input: &TorqueInput) -> usize {
        match input {
            TorqueInput::Joints(_) => 0,
            TorqueInput::PressureA(_) => 1,
            TorqueInput::PressureB(_) => 2,
            TorqueInput::Reference { .. } => 3,
        }
    }
    fn check(input: &TorqueInput) -> Result<(), InputRefused> {
        match *input {
            TorqueInput::Reference {
                torque_nm,
                rate_nm_s,
            } => finite("torque_reference", torque_nm)
                .and_then(|()| finite("torque_reference rate", rate_nm_s)),
            _ => Ok(()),
        }
    }
    fn gate_view(inputs: &[TorqueInput]) -> (f64, f64) {
        let (fb, r, _) = torque_inputs(inputs);
        (r, fb.torque_spring_nm)
    }
    fn update(&mut self, inputs: &[TorqueInput]) -> (f64, LoopState) {
        let (fb, r, rate) = torque_inputs(inputs);
        self.0.update(r, rate, &fb)
    }
    fn update_to(&mut self, inputs: &[TorqueInput], reference: f64, rate: f64) -> (f64, LoopState) {
        let (fb, _, _) = torque_inputs(inputs);
        self.0.update(reference, rate, &fb)
    }
    fn held(&self, inputs: &[TorqueInput]) -> (f64, LoopState) {
        let (fb, r, _) = torque_inputs(inputs);
        (0.0, torque_hold_loop_state(&self.0, r, &fb))
    }
    fn reset(&mut self) {
        self.0.reset()
    }
    fn set_params(&mut self, params: TorqueControllerParams) -> Result<(), GainError> {
        self.0.set_params(params)
    }
    fn mode_name(&self) -> &'static str {
        torque_mode_name(self.0.mode())
    }
}

/// Inputs of the position controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PositionInput {
    Joints(JointFeedback),
    Reference {
        position_rad: f64,
    },
    /// the torque loop's answer to the torque reference of a period (`torque_controller/state`):
    /// which way it saturated (+1, −1, 0), for the anti-windup across the cascade (decision 0013);
    /// not one of the period's inputs
    InnerAnswer {
        saturation_direction: f64,
    },
}

/// The position loop: straight to the valve or a cascade into the torque loop, with the torque
/// loop's answers paired with the updates they judge ([`InnerLoopReports`]).
pub struct PositionLaw(pub PositionController, pub InnerLoopReports);

impl PositionLaw {
    pub fn new(params: PositionControllerParams) -> Result<Self, GainError> {
        PositionController::new(params).map(|c| Self(c, InnerLoopReports::new()))
    }
}

fn position_inputs(inputs: &[PositionInput]) -> (JointFeedback, f64) {
    let mut fb = JointFeedback::default();
    let mut r = 0.0;
    for i in inputs {
        match *i {
            PositionInput::Joints(j) => fb = j,
            PositionInput::Reference { position_rad } => r = position_rad,
            PositionInput::InnerAnswer { .. } => {}
        }
    }
    (fb, r)
}

impl Law for PositionLaw {
    type Input = PositionInput;
    type Output = PositionCommand;
    type Params = PositionControllerParams;
    const SLOTS: usize = 2;
    const JOINTS: usize = 0;
    const REFERENCE: usize = 1;
    const HOLD: HoldBehaviour = HoldBehaviour::KeepLastReference;

    fn slot(input: &PositionInput) -> usize {
        match input {
            PositionInput::Joints(_) | PositionInput::InnerAnswer { .. } => 0,
            PositionInput::Reference { .. } => 1,
        }
    }
    fn check(input: &PositionInput) -> Result<(), InputRefused> {
        match *input {
            PositionInput::Reference { position_rad } => finite("position_reference", position_rad),
            _ => Ok(()),
        }
    }
    fn gate_view(inputs: &[PositionInput]) -> (f64, f64) {
        let (fb, r) = position_inputs(inputs);
        (r, fb.q_load_rad)
    }
    fn update(&mut self, inputs: &[PositionInput]) -> (PositionCommand, LoopState) {
        let (fb, r) = position_inputs(inputs);
        self.0.update(r, &fb)
    }
    fn update_to(
        &mut self,
        inputs: &[PositionInput],
        reference: f64,
        _rate: f64,
    ) -> (PositionCommand, LoopState) {
        let (fb, _) = position_inputs(inputs);
        self.0.update(reference, &fb)
    }
    fn held(&self, inputs: &[PositionInput]) -> (PositionCommand, LoopState) {
        let (fb, r) = position_inputs(inputs);
        let state = LoopState {
            reference: r,
            feedback: fb.q_load_rad,
            error: r - fb.q_load_rad,
            ..Default::default()
        };
        // the safe output: 0 V to the valve, or 0 N·m to the torque loop
        let cmd = match self.0.mode() {
            PositionMode::SehaPi => PositionCommand::Valve { u_v: 0.0 },
            _ => PositionCommand::Torque {
                torque_nm: 0.0,
                rate_nm_s: 0.0,
            },
        };
        (cmd, state)
    }
    fn reset(&mut self) {
        self.0.reset()
    }
    fn set_params(&mut self, params: PositionControllerParams) -> Result<(), GainError> {
        self.0.set_params(params)
    }
    fn mode_name(&self) -> &'static str {
        position_mode_name(self.0.mode())
    }
    fn side_input(&mut self, stamp_ns: StampNs, input: &PositionInput) -> bool {
        match *input {
            PositionInput::InnerAnswer {
                saturation_direction,
            } => {
                self.1.answer(stamp_ns, saturation_direction, &mut self.0);
                true
            }
            _ => false,
        }
    }
    fn state_received(&mut self, stamp_ns: StampNs) -> Option<String> {
        self.1.state_received(stamp_ns).then(|| {
            "lockstep: the torque loop's answer to the previous period did not come; answering without it".into()
        })
    }
    fn may_answer(&self, stamp_ns: StampNs) -> bool {
        self.1.may_answer(stamp_ns)
    }
    fn sent(&mut self, stamp_ns: StampNs, output: &PositionCommand) {
        self.1.sent(stamp_ns, output);
    }
    fn reset_request(&mut self) {
        self.1.reset();
    }
    fn report_values(&self) -> Vec<(&'static str, String)> {
        let (applied, ignored, missed) = self.1.counts();
        vec![(
            "inner_saturation_answers",
            format!("{applied} applied, {ignored} late or unasked, {missed} missed"),
        )]
    }
}

pub type TorqueControllerCore = ControllerCore<TorqueLaw>;
pub type PositionControllerCore = ControllerCore<PositionLaw>;

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn torque(pacing: Pacing, mode: TorqueMode) -> TorqueControllerCore {
        let params = TorqueControllerParams {
            mode,
            ..Default::default()
        };
        ControllerCore::new(
            TorqueLaw::new(params).unwrap(),
            GateParams::default(),
            pacing,
        )
    }

    fn joints(spring_nm: f64) -> TorqueInput {
        TorqueInput::Joints(JointFeedback {
            torque_spring_nm: spring_nm,
            ..Default::default()
        })
    }

    fn reference(torque_nm: f64) -> TorqueInput {
        TorqueInput::Reference {
            torque_nm,
            rate_nm_s: 0.0,
        }
    }

    /// Feeds one lockstep period; returns the answer (if any) after the last input.
    fn period(c: &mut TorqueControllerCore, k: u64, spring_nm: f64, r: f64) -> Option<Answer<f64>> {
        let t = k * MS;
        assert_eq!(c.input(t, TorqueInput::PressureA(1e5)), None);
        assert_eq!(c.input(t, TorqueInput::PressureB(1e5)), None);
        assert_eq!(
            c.input(t, joints(spring_nm)),
            None,
            "no reference of period {k} yet"
        );
        c.input(t, reference(r))
    }

    #[test]
    fn lockstep_acts_once_every_input_has_the_periods_stamp() {
        let mut c = torque(Pacing::Lockstep, TorqueMode::SehaPi);
        let a = period(&mut c, 0, 0.0, 1.0).expect("period 0 is complete");
        assert_eq!(a.stamp_ns, 0);
        assert!(
            a.output > 0.0,
            "PI pushes towards the reference: {}",
            a.output
        );
        assert_eq!(a.state.unwrap().reference, 1.0);
        // a reference for period 1 before its state: nothing yet
        assert_eq!(c.input(MS, reference(1.0)), None);
        assert_eq!(c.samples(), 1);
    }

    #[test]
    fn the_stop_answer_is_the_safe_output_at_the_newest_state_and_disarms() {
        let mut c = torque(Pacing::Lockstep, TorqueMode::SehaPi);
        // before any state: the caller's stamp
        assert_eq!(c.stop_answer(7 * MS).stamp_ns, 7 * MS);
        let a = period(&mut c, 0, 0.0, 1.0).unwrap();
        assert!(a.output > 0.0);
        // the state of period 1 is in, its reference is not
        assert_eq!(c.input(MS, joints(0.0)), None);
        let stop = c.stop_answer(0);
        assert_eq!((stop.stamp_ns, stop.output), (MS, 0.0));
        assert!(stop.state.is_some());
        assert!(!c.armed(), "a later activate starts at the safe output");
    }

    #[test]
    fn a_republished_period_is_answered_again_with_the_same_command() {
        let mut c = torque(Pacing::Lockstep, TorqueMode::SehaPi);
        let first = period(&mut c, 0, 0.0, 1.0).unwrap();
        // the plant re-publishes period 0: pressures, then joints
        assert_eq!(c.input(0, TorqueInput::PressureA(1e5)), None);
        let again = c
            .input(0, joints(0.0))
            .expect("the re-published state is answered");
        assert_eq!(again.output.to_bits(), first.output.to_bits());
        assert_eq!(
            again.state, None,
            "no new loop state: the integrator did not run twice"
        );
        assert_eq!(c.samples(), 1);
    }

    #[test]
    fn a_reference_sent_ahead_does_not_block_the_re_answer() {
        let mut c = torque(Pacing::Lockstep, TorqueMode::SehaPi);
        let first = period(&mut c, 0, 0.0, 1.0).unwrap();
        // period 1's reference arrives before period 1's state (sent ahead); then the plant
        // re-publishes period 0
        assert_eq!(c.input(MS, reference(1.0)), None);
        let again = c.input(0, joints(0.0)).expect("period 0 is answered again");
        assert_eq!(
            (again.stamp_ns, again.output.to_bits()),
            (0, first.output.to_bits())
        );
        // and period 1 is answered as soon as its state is in
        c.input(MS, TorqueInput::PressureA(1e5));
        c.input(MS, TorqueInput::PressureB(1e5));
        let next = c
            .input(MS, joints(0.0))
            .expect("period 1 complete with its state");
        assert_eq!(next.stamp_ns, MS);
        assert!(next.state.is_some());
    }

    #[test]
    fn a_reference_sent_ahead_before_the_period_is_answered_is_not_used_for_it() {
        let mut c = torque(Pacing::Lockstep, TorqueMode::SehaPi);
        let mut twin = torque(Pacing::Lockstep, TorqueMode::SehaPi);
        // period 0: state and its reference, then period 1's reference (sent ahead) before the
        // pressures of period 0 are in
        assert_eq!(c.input(0, joints(0.0)), None);
        assert_eq!(c.input(0, reference(1.0)), None);
        assert_eq!(
            c.input(MS, reference(7.0)),
            None,
            "period 1 has no state yet"
        );
        assert_eq!(c.input(0, TorqueInput::PressureA(1e5)), None);
        let a0 = c
            .input(0, TorqueInput::PressureB(1e5))
            .expect("period 0 is complete with its own reference");
        assert_eq!(a0.stamp_ns, 0);
        assert_eq!(a0.state.unwrap().reference, 1.0, "not period 1's 7 N·m");
        // the same as a controller that never saw a reference ahead (what the in-process loop does)
        let b0 = period(&mut twin, 0, 0.0, 1.0).unwrap();
        assert_eq!(a0.output.to_bits(), b0.output.to_bits());
        // period 1 is answered with the reference that waited for it, once its state is in
        c.input(MS, TorqueInput::PressureA(1e5));
        c.input(MS, TorqueInput::PressureB(1e5));
        let a1 = c.input(MS, joints(0.0)).expect("period 1 complete");
        assert_eq!(a1.state.unwrap().reference, 7.0);
        let b1 = period(&mut twin, 1, 0.0, 7.0).unwrap();
        assert_eq!(a1.output.to_bits(), b1.output.to_bits());
        assert_eq!(c.samples(), 2);
    }

    #[test]
    fn a_period_re_published_before_it_was_answered_uses_its_own_reference() {
        let mut c = torque(Pacing::Lockstep, TorqueMode::SehaPi);
        // period 0's reference and state arrive, period 1's reference too, but pressure B of
        // period 0 was lost; the plant re-publishes period 0 (every topic again)
        c.input(0, reference(1.0));
        c.input(0, joints(0.0));
        c.input(0, TorqueInput::PressureA(1e5));
        c.input(MS, reference(7.0));
        assert_eq!(c.input(0, TorqueInput::PressureA(1e5)), None);
        assert_eq!(c.input(0, joints(0.0)), None, "pressure B still missing");
        let a = c
            .input(0, TorqueInput::PressureB(1e5))
            .expect("the re-published copy completes period 0");
        assert_eq!((a.stamp_ns, a.state.unwrap().reference), (0, 1.0));
        // a late copy of an input of period 0 does not answer it again
        assert_eq!(c.input(0, TorqueInput::PressureB(1e5)), None);
        assert_eq!(c.samples(), 1);
    }

    #[test]
    fn a_reset_drops_the_inputs_sent_ahead() {
        let mut c = torque(Pacing::Lockstep, TorqueMode::SehaPi);
        period(&mut c, 0, 0.0, 1.0).unwrap();
        c.input(MS, reference(1.0)); // sent ahead for period 1 of the old run
        c.reset();
        // the plant's fresh state after its reset is period 1: it waits for a fresh reference
        c.input(MS, TorqueInput::PressureA(1e5));
        c.input(MS, TorqueInput::PressureB(1e5));
        assert_eq!(
            c.input(MS, joints(0.0)),
            None,
            "the reference from before the reset was dropped with it"
        );
        let a = c
            .input(MS, reference(0.5))
            .expect("answered with the fresh one");
        assert_eq!(a.state.unwrap().reference, 0.5);
    }

    #[test]
    fn a_late_reference_is_a_controlled_hold_that_ramps_and_resumes_on_a_fresh_near_one() {
        // decision 0010, with the default reference timeout (0.1 s) and torque ramp (0.2 s)
        let mut rt = torque(Pacing::Realtime, TorqueMode::SehaPi);
        rt.input(0, TorqueInput::PressureA(1e5));
        rt.input(0, TorqueInput::PressureB(1e5));
        rt.input(0, reference(1.0));
        assert!(rt.input(0, joints(0.0)).unwrap().output != 0.0);
        // 30 ms old: still followed
        assert!(rt.input(30 * MS, joints(0.0)).unwrap().output != 0.0);
        assert!(!rt.report().message.contains("hold"));
        // 150 ms old: a hold, still controlling (to the ramping reference), still armed
        let held = rt.input(150 * MS, joints(0.0)).unwrap();
        assert!(held.output != 0.0, "a hold keeps controlling");
        assert!(rt.armed());
        assert!(
            rt.report().message.contains("controlled hold"),
            "{:?}",
            rt.report()
        );
        assert!(rt
            .report()
            .get("last_fault")
            .unwrap()
            .contains("reference late"));
        // once the ramp has ended: the safe output, still holding
        assert_eq!(rt.input(400 * MS, joints(0.0)).unwrap().output, 0.0);
        assert!(rt.armed());
        // a fresh reference far from the measured torque does not resume
        rt.input(401 * MS, reference(20.0));
        assert_eq!(rt.input(401 * MS, joints(0.0)).unwrap().output, 0.0);
        // one near the measured torque does
        rt.input(402 * MS, reference(1.0));
        assert!(rt.input(402 * MS, joints(0.0)).unwrap().output != 0.0);
        assert!(!rt.report().message.contains("hold"));
        assert_eq!(rt.report().get("holds"), Some("1"));
    }

    #[test]
    fn estop_holds_until_reset_and_reset_refuses_old_references() {
        let mut c = torque(Pacing::Lockstep, TorqueMode::SehaPi);
        period(&mut c, 0, 0.0, 1.0).unwrap();
        c.set_estop(true);
        assert_eq!(period(&mut c, 1, 0.0, 1.0).unwrap().output, 0.0);
        c.set_estop(false);
        // still held: an e-stop needs a reset
        assert!(matches!(c.take_logs()[..], [Log::Error(_)]));
        c.reset();
        // after the reset (at the newest state, period 1) the reference of period 0 is stale
        c.input(MS, TorqueInput::PressureA(1e5));
        c.input(MS, TorqueInput::PressureB(1e5));
        c.input(MS, joints(0.0));
        // state 0 re-published with its old reference: from before the reset
        c.input(0, TorqueInput::PressureA(1e5));
        c.input(0, TorqueInput::PressureB(1e5));
        c.input(0, joints(0.0));
        assert_eq!(c.input(0, reference(1.0)).unwrap().output, 0.0);
        assert!(c
            .report()
            .get("last_fault")
            .unwrap()
            .contains("before the reset"));
        assert!(period(&mut c, 2, 0.0, 1.0).unwrap().output != 0.0);
        assert!(c.armed());
    }

    #[test]
    fn a_live_gain_takes_effect_at_the_next_sample() {
        let mut c = torque(Pacing::Lockstep, TorqueMode::SehaPi);
        let before = period(&mut c, 0, 0.0, 1.0).unwrap().output;
        let mut p = TorqueControllerParams::default();
        p.seha_pi.p *= 2.0;
        c.set_params(p.clone(), GateParams::default()).unwrap();
        c.reset(); // compare without the integrator of period 0
        let after = period(&mut c, 1, 0.0, 1.0).unwrap().output;
        // the same as a controller that had the new gain from the start
        let mut fresh = ControllerCore::new(
            TorqueLaw::new(p).unwrap(),
            GateParams::default(),
            Pacing::Lockstep,
        );
        let expected = period(&mut fresh, 1, 0.0, 1.0).unwrap().output;
        assert_eq!(after.to_bits(), expected.to_bits());
        assert_ne!(after.to_bits(), before.to_bits());
    }

    #[test]
    fn a_refused_gain_changes_nothing() {
        let mut c = torque(Pacing::Lockstep, TorqueMode::SehaPi);
        let mut reference = torque(Pacing::Lockstep, TorqueMode::SehaPi);
        let mut p = TorqueControllerParams {
            mode: TorqueMode::Mb,
            ..Default::default()
        };
        p.seha_pi.p = f64::NAN;
        // the node's spec refuses this before it gets here; the core refuses it as well
        assert!(c.set_params(p, GateParams::default()).is_err());
        assert_eq!(c.mode_name(), "seha_pi");
        let a = period(&mut c, 0, 0.0, 1.0).unwrap().output;
        let b = period(&mut reference, 0, 0.0, 1.0).unwrap().output;
        assert_eq!(a.to_bits(), b.to_bits());
    }

    #[test]
    fn an_input_with_an_invalid_stamp_is_refused_and_counted_never_read_as_zero() {
        let mut c = torque(Pacing::Lockstep, TorqueMode::SehaPi);
        c.input(0, TorqueInput::PressureA(1e5));
        c.input(0, TorqueInput::PressureB(1e5));
        c.input(0, joints(0.0));
        // read as t = 0 it would complete period 0 with this reference
        assert_eq!(
            c.input_stamped(crate::stamp_ns(-1, 0), reference(3.0)),
            None
        );
        assert_eq!(c.dropped(), 1);
        assert_eq!(c.report().get("dropped_invalid_stamp"), Some("1"));
        let a = c
            .input_stamped(Ok(0), reference(1.0))
            .expect("the valid one completes it");
        assert_eq!(a.state.unwrap().reference, 1.0);
    }

    #[test]
    fn realtime_answers_every_state_with_the_safe_output_before_the_first_reference() {
        // decision 0010: an alive controller answers every state, so the plant's command timeout
        // fires only when the controller is gone
        let mut rt = torque(Pacing::Realtime, TorqueMode::SehaPi);
        rt.input(0, TorqueInput::PressureA(1e5));
        rt.input(0, TorqueInput::PressureB(1e5));
        let before = rt
            .input(0, joints(0.3))
            .expect("a state is answered before any reference");
        assert_eq!(
            (before.stamp_ns, before.output),
            (0, 0.0),
            "the safe output"
        );
        assert!(!rt.armed());
        assert!(
            rt.report().message.contains("no reference yet"),
            "{}",
            rt.report().message
        );
        rt.input(0, reference(1.0));
        // from then on each fresh state is answered, with the newest other inputs, and only a
        // state triggers an answer
        for k in 1..4 {
            let a = rt.input(k * MS, joints(0.0)).expect("every state answered");
            assert_eq!(a.stamp_ns, k * MS);
            assert_eq!(rt.input(k * MS, TorqueInput::PressureA(1e5)), None);
        }
        assert_eq!(rt.samples(), 4);
    }

    #[test]
    fn a_live_gate_timeout_takes_effect_at_the_next_sample() {
        let mut rt = torque(Pacing::Realtime, TorqueMode::SehaPi);
        rt.input(0, TorqueInput::PressureA(1e5));
        rt.input(0, TorqueInput::PressureB(1e5));
        rt.input(0, reference(1.0));
        rt.input(0, joints(0.0)).unwrap();
        rt.input(30 * MS, joints(0.0)).unwrap();
        assert!(!rt.report().message.contains("hold"));
        let gate = GateParams {
            command_timeout_s: 0.02,
            ..GateParams::default()
        };
        rt.set_params(TorqueControllerParams::default(), gate)
            .unwrap();
        // the same 30 ms old reference is now late
        rt.input(31 * MS, joints(0.0)).unwrap();
        assert!(
            rt.report().message.contains("controlled hold"),
            "{:?}",
            rt.report()
        );
    }

    #[test]
    fn the_safe_output_state_of_an_mb_mode_is_in_pascal() {
        let mut c = torque(Pacing::Lockstep, TorqueMode::Mb);
        // a reference 20 N·m from the measured torque cannot arm the gate (window 5 N·m)
        c.input(0, TorqueInput::PressureA(3e5));
        c.input(0, TorqueInput::PressureB(1e5));
        c.input(0, joints(0.0));
        let a = c.input(0, reference(20.0)).unwrap();
        assert_eq!(a.output, 0.0);
        let s = a.state.unwrap();
        let vr = TorqueControllerParams::default()
            .mb
            .model
            .displacement_m3_per_rad;
        // the MB loop reports pressure differences: the hold state must too (decision 0011)
        assert_eq!(s.feedback, 2e5);
        assert_eq!(s.reference.to_bits(), (20.0 / vr).to_bits());
    }

    #[test]
    fn non_finite_references_are_dropped_and_counted() {
        let mut c = torque(Pacing::Lockstep, TorqueMode::SehaPi);
        assert_eq!(c.input(0, reference(f64::NAN)), None);
        assert_eq!(c.dropped(), 1);
        assert_eq!(c.report().level, Level::Warn);
    }

    #[test]
    fn mode_names_are_the_parameter_spellings() {
        for m in [
            TorqueMode::SehaPi,
            TorqueMode::Mb,
            TorqueMode::MbFeedforward,
        ] {
            assert_eq!(torque_mode_name(m).parse::<TorqueMode>(), Ok(m));
        }
        for m in [
            PositionMode::SehaPi,
            PositionMode::SehaCascade,
            PositionMode::MbCascade,
            PositionMode::MbTrajectory,
        ] {
            assert_eq!(position_mode_name(m).parse::<PositionMode>(), Ok(m));
        }
        let mut c = torque(Pacing::Lockstep, TorqueMode::SehaPi);
        let p = TorqueControllerParams {
            mode: TorqueMode::Mb,
            ..Default::default()
        };
        c.set_params(p, GateParams::default()).unwrap();
        assert_eq!(period(&mut c, 0, 0.0, 0.0).unwrap().mode, "mb");
    }

    #[test]
    fn lockstep_cascade_waits_for_the_torque_loops_answer_before_the_next_period() {
        // decision 0013: the in-process loop applies the torque loop's saturation before the next
        // position update; the graph's position core must do the same at the same point
        let params = PositionControllerParams {
            mode: PositionMode::MbCascade,
            ..Default::default()
        };
        let mut c = ControllerCore::new(
            PositionLaw::new(params).unwrap(),
            GateParams::default(),
            Pacing::Lockstep,
        );
        let joints = PositionInput::Joints(JointFeedback::default());
        let r = PositionInput::Reference { position_rad: 0.01 };
        c.input(0, joints);
        assert!(c.input(0, r).is_some(), "period 0 answered");
        c.input(MS, r);
        assert_eq!(
            c.input(MS, joints),
            None,
            "period 1 waits for the answer to 0"
        );
        // the answer to period 0 completes period 1
        let inner = PositionInput::InnerAnswer {
            saturation_direction: 1.0,
        };
        let a = c
            .input(0, inner)
            .expect("answered once the torque loop's answer is in");
        assert_eq!(a.stamp_ns, MS);
        assert!(c
            .report()
            .get("inner_saturation_answers")
            .unwrap()
            .starts_with("1 applied"));
        // a re-published period 1 is still re-answered while the answer to 1 is awaited
        assert_eq!(c.input(MS, joints).map(|a| a.stamp_ns), Some(MS));
    }

    #[test]
    fn position_cascade_holds_with_zero_torque_and_seha_pi_with_zero_volts() {
        for (mode, safe) in [
            (
                PositionMode::MbCascade,
                PositionCommand::Torque {
                    torque_nm: 0.0,
                    rate_nm_s: 0.0,
                },
            ),
            (PositionMode::SehaPi, PositionCommand::Valve { u_v: 0.0 }),
        ] {
            let params = PositionControllerParams {
                mode,
                ..Default::default()
            };
            let mut c = ControllerCore::new(
                PositionLaw::new(params).unwrap(),
                GateParams::default(),
                Pacing::Lockstep,
            );
            let j = PositionInput::Joints(JointFeedback::default());
            c.input(0, j);
            // a reference 10 rad away cannot arm the gate (window 5)
            let a = c
                .input(0, PositionInput::Reference { position_rad: 10.0 })
                .unwrap();
            assert_eq!(a.output, safe, "{mode:?}");
            assert!(!c.armed());
        }
    }
}
