//! The plant's per-period behaviour: the simulated joint behind the actuator guard.
//!
//! Lockstep: the plant holds period k's sample until the command stamped k is in, then applies what
//! the guard allows over the period and samples period k + 1. Realtime: each wall-clock tick
//! advances every period that elapsed (the simulated time follows the wall clock; [`crate::tick`])
//! with the newest valid command held; a tick with no answer to the previous state is a missed
//! period, split into "command late" and "no command" ([`MissedPeriods`]). Lifecycle: active = armed; any other state, a latched fault or the e-stop applies
//! the safe state (docs/decisions/0007-safe-state.md).

use crate::lifecycle::{self, Transition};
use crate::tick::MissedPeriods;
use crate::{percentile, InvalidStamp, Level, Log, Pacing, Report, StampNs};
use limbact_control::JointFeedback;
use limbact_hydraulics::{
    ArmOutputs, Measurement, Mechanics, Plant, PlantError, PlantOutputs, PlantParams,
};
use limbact_safety::{ActuatorGuard, GuardInputs, GuardParams, GuardRefusal};

#[derive(Debug, thiserror::Error)]
pub enum PlantCoreError {
    #[error("plant: {0}")]
    Plant(#[from] PlantError),
    #[error("period_s {0} s is not a positive whole number of nanoseconds")]
    Period(f64),
}

/// Why `~/reset` did nothing, or not everything.
#[derive(Debug, thiserror::Error)]
pub enum ResetError {
    #[error("reset refused: {0}")]
    Plant(#[from] PlantError),
    /// the guard cannot be reset (the e-stop is still pressed)
    #[error("reset refused: {0}")]
    Guard(#[from] GuardRefusal),
    /// reset done, but the guard could not be re-armed
    #[error("{done}; not re-armed: {reason}")]
    NotRearmed { done: String, reason: ArmRefused },
}

/// Why the plant could not be armed (configure + activate).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ArmRefused {
    #[error("finalized")]
    Finalized,
    #[error(transparent)]
    Guard(#[from] GuardRefusal),
}

/// What the plant core is built from (the node's validated parameters).
#[derive(Debug, Clone)]
pub struct PlantConfig {
    pub plant: PlantParams,
    pub guard: GuardParams,
    pub period_s: f64,
    pub pacing: Pacing,
    /// configure and activate at start and re-arm on reset
    pub autostart: bool,
}

/// One period's sample, measured once (re-published as often as needed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantSample {
    pub stamp_ns: StampNs,
    pub measured: Measurement,
    pub truth: PlantOutputs,
    /// V_r·(P_A − P_B) from the pressure sensors
    pub actuator_torque_nm: f64,
    /// torque on the load: the spring torque (SEHA) or V_r·ΔP (rigid)
    pub load_torque_nm: f64,
    /// variance of the chamber pressure sensors (quantisation), Pa²
    pub pressure_variance_pa2: f64,
    /// `load: arm`: the cuff sensor's reading and the arm's truth
    pub arm: Option<ArmSample>,
}

/// The arm of one period (`load: arm`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmSample {
    /// τ_int as the cuff sensor measures it (noise, quantisation), N·m
    pub interaction_measured_nm: f64,
    pub truth: ArmOutputs,
}

impl PlantSample {
    fn of(plant: &mut Plant, stamp_ns: StampNs) -> Self {
        // the encoders and pressures first, then the cuff sensor: the order of the in-process
        // diagnostic study (limbact_experiments::diagnostic), whose noise draws this repeats
        let measured = plant.measure();
        let arm = plant
            .measure_interaction_torque_nm()
            .zip(plant.arm_outputs())
            .map(|(interaction_measured_nm, truth)| ArmSample {
                interaction_measured_nm,
                truth,
            });
        let truth = plant.outputs();
        let p = plant.params();
        let actuator_torque_nm = p.actuator.displacement_m3_per_rad
            * (measured.chamber_pressure_a_pa - measured.chamber_pressure_b_pa);
        let load_torque_nm = match p.mechanics {
            Mechanics::Seha => measured.torque_spring_nm,
            Mechanics::Rigid => actuator_torque_nm,
        };
        let res = p.sensors.pressure_resolution_pa;
        Self {
            stamp_ns,
            measured,
            truth,
            actuator_torque_nm,
            load_torque_nm,
            pressure_variance_pa2: res * res / 12.0, // quantisation noise
            arm,
        }
    }

    /// What a controller reads from this sample's `joint_states`: encoders and the load torque
    /// (effort[load]); the chamber pressures come on their own topics and are 0 here.
    pub fn joint_feedback(&self) -> JointFeedback {
        let m = &self.measured;
        JointFeedback {
            q_act_rad: m.q_act_rad,
            qd_act_rad_s: m.qd_act_rad_s,
            q_load_rad: m.q_load_rad,
            qd_load_rad_s: m.qd_load_rad_s,
            chamber_pressure_a_pa: 0.0,
            chamber_pressure_b_pa: 0.0,
            torque_spring_nm: self.load_torque_nm,
        }
    }

    fn guard_inputs(&self) -> GuardInputs {
        let m = &self.measured;
        GuardInputs {
            torque_nm: self.actuator_torque_nm,
            q_act_rad: m.q_act_rad,
            q_load_rad: m.q_load_rad,
            qd_act_rad_s: m.qd_act_rad_s,
            qd_load_rad_s: m.qd_load_rad_s,
            chamber_pressure_a_pa: m.chamber_pressure_a_pa,
            chamber_pressure_b_pa: m.chamber_pressure_b_pa,
        }
    }
}

/// What an incoming command does to the period.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandEffect {
    /// lockstep: the current period's command is in (valid or not: the guard decides what is
    /// applied); call [`PlantCore::advance`]
    Advance,
    /// keep waiting (an older or newer period's command, or realtime)
    Wait,
}

#[derive(Debug, Default, Clone)]
struct Stats {
    periods: u64,
    /// commands whose stamp is not a time: refused, counted, never applied
    invalid_stamps: u64,
    /// messages the shell could not read
    undecodable: u64,
    missed: MissedPeriods,
    publish_errors: u64,
    latencies_us: Vec<f64>,
    last_error: String,
    /// lowest circuit pressure since the last report (plant-model.md: below tank must show)
    min_pressure_pa: Option<f64>,
    /// periods whose lowest pressure was below tank, since the start
    cavitation_periods: u64,
}

impl Stats {
    /// The lowest pressure and cavitation of each simulated period.
    fn note_pressures(&mut self, truth: &PlantOutputs) {
        self.min_pressure_pa = Some(
            self.min_pressure_pa
                .map_or(truth.min_pressure_pa, |p| p.min(truth.min_pressure_pa)),
        );
        self.cavitation_periods += u64::from(truth.cavitation);
    }
}

/// The plant node's core.
pub struct PlantCore {
    plant: Plant,
    guard: ActuatorGuard,
    period_ns: u64,
    period_s: f64,
    pacing: Pacing,
    autostart: bool,
    state: u8,
    period_index: u64,
    current: PlantSample,
    answered: bool,
    /// the valve's controller stopped cleanly (its last command said so): the periods after it
    /// are not missed ones, nobody is commanding
    commands_ended: bool,
    last_command_age_s: f64,
    /// realtime: wall clock of the last advance; a later one more than a period late is the
    /// plant's own stall
    last_advance_ns: Option<StampNs>,
    stats: Stats,
    transitions: Vec<Transition>,
    logs: Vec<Log>,
}

/// T in whole nanoseconds.
pub fn period_ns(period_s: f64) -> Option<u64> {
    if !(period_s.is_finite() && period_s > 0.0 && period_s <= 1.0) {
        return None;
    }
    let ns = (period_s * 1e9).round();
    ((ns - period_s * 1e9).abs() <= 1e-3).then_some(ns as u64)
}

impl PlantCore {
    /// Builds the plant and takes the first sample: stamp 0 in lockstep, `wall_ns` in realtime.
    /// With `autostart` the guard is armed at once.
    pub fn new(cfg: PlantConfig, wall_ns: StampNs) -> Result<Self, PlantCoreError> {
        let period_ns = period_ns(cfg.period_s).ok_or(PlantCoreError::Period(cfg.period_s))?;
        let mut plant = Plant::new(cfg.plant)?;
        let stamp = match cfg.pacing {
            Pacing::Lockstep => 0,
            Pacing::Realtime => wall_ns,
        };
        let current = PlantSample::of(&mut plant, stamp);
        let mut core = Self {
            plant,
            guard: ActuatorGuard::new(cfg.guard),
            period_ns,
            period_s: cfg.period_s,
            pacing: cfg.pacing,
            autostart: cfg.autostart,
            state: lifecycle::UNCONFIGURED,
            period_index: 0,
            current,
            answered: false,
            commands_ended: false,
            last_command_age_s: f64::NAN,
            last_advance_ns: None,
            stats: Stats::default(),
            transitions: Vec::new(),
            logs: Vec::new(),
        };
        if core.autostart {
            let now = core.now(wall_ns);
            if let Err(reason) = core.arm(now) {
                core.logs.push(Log::Warn(format!("not armed: {reason}")));
            }
        }
        Ok(core)
    }

    /// The plant's clock: the current period's stamp in lockstep, the wall clock in realtime.
    fn now(&self, wall_ns: StampNs) -> StampNs {
        match self.pacing {
            Pacing::Lockstep => self.current.stamp_ns,
            Pacing::Realtime => wall_ns,
        }
    }

    pub fn current(&self) -> &PlantSample {
        &self.current
    }
    pub fn plant(&self) -> &Plant {
        &self.plant
    }
    pub fn guard(&self) -> &ActuatorGuard {
        &self.guard
    }
    pub fn lifecycle_state(&self) -> u8 {
        self.state
    }
    pub fn period_s(&self) -> f64 {
        self.period_s
    }
    pub fn periods(&self) -> u64 {
        self.stats.periods
    }

    /// Lifecycle transitions taken since the last call (for `~/transition_event`).
    pub fn take_transitions(&mut self) -> Vec<Transition> {
        std::mem::take(&mut self.transitions)
    }
    /// Log lines since the last call (for `/rosout`).
    pub fn take_logs(&mut self) -> Vec<Log> {
        std::mem::take(&mut self.logs)
    }

    fn take(&mut self, now: StampNs, id: u8, label: &'static str, to: u8) {
        let from = self.state;
        self.state = to;
        self.transitions.push(Transition {
            stamp_ns: now,
            id,
            label,
            from,
            to,
        });
        self.logs.push(Log::Info(format!(
            "lifecycle: {label}: {} → {}",
            lifecycle::label(from),
            lifecycle::label(to)
        )));
    }

    /// configure (if needed) and activate: arms the guard.
    fn arm(&mut self, now: StampNs) -> Result<(), ArmRefused> {
        if self.state == lifecycle::FINALIZED {
            return Err(ArmRefused::Finalized);
        }
        if self.state == lifecycle::UNCONFIGURED {
            self.take(now, lifecycle::CONFIGURE, "configure", lifecycle::INACTIVE);
        }
        if self.state == lifecycle::INACTIVE {
            self.guard.activate(now)?;
            self.take(now, lifecycle::ACTIVATE, "activate", lifecycle::ACTIVE);
        }
        Ok(())
    }

    /// The guard latched a fault: an active node drops to inactive.
    fn follow_guard(&mut self, now: StampNs) {
        if self.state == lifecycle::ACTIVE && !self.guard.is_active() {
            if let Some(f) = self.guard.latched() {
                self.logs.push(Log::Error(format!("safe state: {f}")));
            }
            self.take(
                now,
                lifecycle::DEACTIVATE,
                "deactivate",
                lifecycle::INACTIVE,
            );
        }
    }

    /// A `valve_command` arrived. A command whose stamp is not a time is refused and counted (it
    /// never reaches the guard, and is never read as t = 0).
    pub fn command(
        &mut self,
        wall_ns: StampNs,
        stamp: Result<StampNs, InvalidStamp>,
        u_v: f64,
    ) -> CommandEffect {
        let stamp = match stamp {
            Ok(s) => s,
            Err(e) => {
                self.stats.invalid_stamps += 1;
                self.stats.last_error = format!("valve_command {u_v} V refused: {e}");
                return CommandEffect::Wait;
            }
        };
        let now = self.now(wall_ns);
        match self.guard.offer(now, stamp, u_v) {
            Ok(()) => self.commands_ended = false,
            Err(reason) => {
                self.stats.last_error =
                    format!("valve_command {u_v} V stamped {stamp} ns dropped: {reason:?}")
            }
        }
        if stamp != self.current.stamp_ns {
            if self.pacing == Pacing::Realtime {
                // a command for a period that has ended: a missed period was late, not absent
                self.stats.missed.on_command_for_past(stamp);
            }
            return CommandEffect::Wait;
        }
        match self.pacing {
            Pacing::Lockstep => CommandEffect::Advance,
            Pacing::Realtime => {
                if !self.answered {
                    let latency_ns = wall_ns.saturating_sub(self.current.stamp_ns);
                    self.stats.latencies_us.push(latency_ns as f64 * 1e-3);
                    self.answered = true;
                }
                CommandEffect::Wait
            }
        }
    }

    /// The command stamped `stamp_ns` (already offered through [`Self::command`]) was its sender's
    /// last: a controller's clean shutdown or deactivate (decision 0010). The safe state from now
    /// on, nothing latched, the node stays armed and applies the next controller's commands; true
    /// when the guard took it (an accepted command), false for a marker on a dropped command.
    pub fn controlled_stop(&mut self, stamp_ns: StampNs) -> bool {
        let ended = self.guard.end_of_commands(stamp_ns);
        if ended {
            self.commands_ended = true;
            self.logs.push(Log::Info(
                "the valve's controller stopped cleanly (its last command said so): safe state \
                 (0 V) until the next controller's commands, nothing latched"
                    .into(),
            ));
        }
        ended
    }

    /// Realtime: a tick of the wall-clock timer that stands for `elapsed` periods (1, or more when
    /// the timer woke up late; 0 does nothing). Every elapsed period is simulated with the command
    /// held, none is replayed later.
    pub fn tick(&mut self, wall_ns: StampNs, elapsed: u64) -> Result<&PlantSample, PlantCoreError> {
        if elapsed == 0 {
            return Ok(&self.current);
        }
        let answered = self.answered || self.period_index == 0 || self.commands_ended;
        self.stats
            .missed
            .on_tick(self.current.stamp_ns, answered, elapsed);
        self.advance_periods(wall_ns, elapsed)
    }

    /// Applies what the guard allows over the current period and samples the next one.
    pub fn advance(&mut self, wall_ns: StampNs) -> Result<&PlantSample, PlantCoreError> {
        self.advance_periods(wall_ns, 1)
    }

    fn advance_periods(
        &mut self,
        wall_ns: StampNs,
        n: u64,
    ) -> Result<&PlantSample, PlantCoreError> {
        let now = self.now(wall_ns);
        if self.pacing == Pacing::Realtime {
            self.excuse_own_stall(now);
        }
        let applied = self.guard.applied(now, &self.current.guard_inputs());
        self.last_command_age_s = applied.command_age_s.unwrap_or(f64::NAN);
        self.follow_guard(now);
        for _ in 0..n {
            self.plant.advance(applied.u_v, self.period_s)?;
        }
        self.period_index += n;
        self.stats.periods += n;
        let stamp = self.stamp_of_period(wall_ns);
        self.current = PlantSample::of(&mut self.plant, stamp);
        self.stats.note_pressures(&self.current.truth);
        self.answered = false;
        Ok(&self.current)
    }

    /// Realtime: an advance at `now_ns` more than 1.5 periods after the previous one means the
    /// plant itself did not run (its loop or its timer was stalled, as a VM does to every process
    /// at once): the time past the scheduled tick is excused from the command age, since no state
    /// was published that a controller could have answered (decision 0010, "own stalls").
    fn excuse_own_stall(&mut self, now_ns: StampNs) {
        if let Some(prev) = self.last_advance_ns.replace(now_ns) {
            let scheduled = prev + self.period_ns;
            if now_ns > scheduled + self.period_ns / 2 {
                self.guard.own_stall(scheduled, now_ns);
            }
        }
    }

    /// The stamp of the current period index: k·T in lockstep, the wall clock in realtime.
    fn stamp_of_period(&self, wall_ns: StampNs) -> StampNs {
        match self.pacing {
            Pacing::Lockstep => self.period_index * self.period_ns,
            Pacing::Realtime => wall_ns,
        }
    }

    /// The latched e-stop input.
    pub fn set_estop(&mut self, pressed: bool, wall_ns: StampNs) {
        self.guard.set_estop(pressed);
        self.logs.push(if pressed {
            Log::Error("e-stop pressed: safe state latched".into())
        } else {
            Log::Info("e-stop released: reset to clear the latch".into())
        });
        let now = self.now(wall_ns);
        self.follow_guard(now);
    }

    /// New (validated) safety limits: in force from this period.
    pub fn set_guard_params(&mut self, params: GuardParams) {
        self.guard.set_params(params);
    }

    /// A lifecycle request towards `goal` (transition `id`/`label`); true when taken.
    pub fn change_state(
        &mut self,
        wall_ns: StampNs,
        id: u8,
        label: &'static str,
        goal: u8,
    ) -> bool {
        let now = self.now(wall_ns);
        let ok = match goal {
            lifecycle::ACTIVE => match self.guard.activate(now) {
                Ok(()) => true,
                Err(reason) => {
                    self.logs
                        .push(Log::Warn(format!("activate refused: {reason}")));
                    false
                }
            },
            _ => {
                self.guard.deactivate();
                true
            }
        };
        if ok {
            self.take(now, id, label, goal);
        }
        ok
    }

    /// `~/reset`: a fresh plant from `params`, the guard's latch cleared (disarmed), re-armed with
    /// `autostart`. The fresh state gets the *next* period's stamp, never one already published: a
    /// copy of the old state still in flight cannot pass for the fresh one, and commands stamped
    /// before the re-arm are stale (issue 11). Ok carries what was done, Err why nothing (or not
    /// everything) was.
    pub fn reset(&mut self, params: PlantParams, wall_ns: StampNs) -> Result<String, ResetError> {
        let fresh = Plant::new(params)?;
        self.guard.reset()?;
        self.plant = fresh;
        let now = self.now(wall_ns);
        // the guard is disarmed by the reset: an active node says so
        if self.state == lifecycle::ACTIVE {
            self.take(
                now,
                lifecycle::DEACTIVATE,
                "deactivate",
                lifecycle::INACTIVE,
            );
        }
        self.period_index += 1;
        let stamp = self.stamp_of_period(wall_ns);
        self.current = PlantSample::of(&mut self.plant, stamp);
        self.answered = false;
        let now = self.now(wall_ns);
        let armed = if self.autostart {
            self.arm(now)
        } else {
            Ok(())
        };
        let p = self.plant.params();
        let what = format!(
            "reset: {:?} mechanics, load {:?}, {}",
            p.mechanics,
            p.load,
            lifecycle::label(self.state)
        );
        self.logs.push(Log::Info(what.clone()));
        match armed {
            Ok(()) => Ok(what),
            Err(reason) => Err(ResetError::NotRearmed { done: what, reason }),
        }
    }

    /// A message the shell could not read (bad encoding, wrong shape).
    pub fn undecodable(&mut self, what: String) {
        self.stats.undecodable += 1;
        self.stats.last_error = what;
    }

    /// A publish that failed: counted, never fatal (a stuck observer must not stop the plant).
    pub fn publish_failed(&mut self, what: String) {
        self.stats.publish_errors += 1;
        self.stats.last_error = what;
    }

    /// Invalid stamps refused so far.
    pub fn invalid_stamps(&self) -> u64 {
        self.stats.invalid_stamps
    }

    /// The `/diagnostics` status (drains the latency window).
    pub fn report(&mut self) -> Report {
        let mut lat = std::mem::take(&mut self.stats.latencies_us);
        lat.sort_by(f64::total_cmp);
        let c = self.guard.counters();
        let min_pressure_pa = self.stats.min_pressure_pa.take().unwrap_or(f64::NAN);
        let s = &self.stats;
        let (level, message) = match (self.guard.latched(), self.state) {
            (Some(f), _) => (Level::Error, format!("safe state latched: {f}")),
            (None, lifecycle::ACTIVE) if s.missed.missed() > 0 => (
                Level::Warn,
                format!("armed, {} missed periods", s.missed.missed()),
            ),
            (None, lifecycle::ACTIVE) if s.cavitation_periods > 0 => (
                Level::Warn,
                format!(
                    "armed, pressure below tank (cavitation, not modelled) in {} periods",
                    s.cavitation_periods
                ),
            ),
            (None, lifecycle::ACTIVE) if self.commands_ended => (
                Level::Ok,
                "armed, safe state: the valve's controller stopped cleanly".to_string(),
            ),
            (None, lifecycle::ACTIVE) => (Level::Ok, "armed".to_string()),
            (None, st) => (
                Level::Warn,
                format!("{} (safe state)", lifecycle::label(st)),
            ),
        };
        Report::new(level, "actuator", message)
            .value("lifecycle_state", lifecycle::label(self.state))
            .value(
                "last_fault",
                self.guard
                    .latched()
                    .map(|f| f.to_string())
                    .unwrap_or_default(),
            )
            .value("command_age_s", self.last_command_age_s)
            .value("periods", s.periods)
            .value("sim_time_s", self.current.stamp_ns as f64 * 1e-9)
            .value("missed_periods", s.missed.missed())
            .value("missed_late_command", s.missed.late)
            .value("missed_no_command", s.missed.no_command)
            .value("skipped_ticks", s.missed.skipped_ticks)
            .value(
                "dropped_commands",
                c.dropped() + s.undecodable + s.invalid_stamps,
            )
            .value("dropped_invalid_stamp", s.invalid_stamps)
            .value("dropped_not_finite", c.dropped_not_finite)
            .value("dropped_out_of_range", c.dropped_out_of_range)
            .value("dropped_stale", c.dropped_stale)
            .value("own_stalls_excused", c.own_stalls)
            .value("controlled_stops", c.controlled_stops)
            .value("dropped_future", c.dropped_future)
            .value("limit_hits", c.limit_hits())
            .value("torque_limit_hits", c.torque_limit_hits)
            .value("position_limit_hits", c.position_limit_hits)
            .value("pressure_limit_hits", c.pressure_limit_hits)
            .value("faults", c.faults)
            .value("loop_overruns", s.missed.missed())
            .value("publish_errors", s.publish_errors)
            .value("latency_p50_us", format!("{:.1}", percentile(&lat, 0.5)))
            .value("latency_p99_us", format!("{:.1}", percentile(&lat, 0.99)))
            .value(
                "latency_max_us",
                format!("{:.1}", lat.last().copied().unwrap_or(f64::NAN)),
            )
            .value("min_pressure_pa", min_pressure_pa)
            .value("cavitation_periods", s.cavitation_periods)
            .value("last_error", &s.last_error)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use limbact_hydraulics::LoadCondition;

    const MS: u64 = 1_000_000;

    fn config(pacing: Pacing, autostart: bool) -> PlantConfig {
        let plant = PlantParams {
            mechanics: Mechanics::Rigid,
            load: LoadCondition::Blocked,
            ..Default::default()
        };
        PlantConfig {
            plant,
            guard: GuardParams::default(),
            period_s: 1e-3,
            pacing,
            autostart,
        }
    }

    #[test]
    fn lockstep_advances_only_on_the_current_periods_command() {
        let mut p = PlantCore::new(config(Pacing::Lockstep, true), 0).unwrap();
        assert_eq!(p.current().stamp_ns, 0);
        // a command for a later period does not complete this one
        assert_eq!(p.command(0, Ok(MS), 1.0), CommandEffect::Wait);
        assert_eq!(p.command(0, Ok(0), 1.0), CommandEffect::Advance);
        assert_eq!(p.advance(0).unwrap().stamp_ns, MS);
        assert_eq!(p.periods(), 1);
        // the applied command shows in the truth of the next period
        assert_eq!(p.current().truth.u_v, 1.0);
    }

    #[test]
    fn an_invalid_stamp_is_refused_and_counted_never_read_as_zero() {
        let mut p = PlantCore::new(config(Pacing::Lockstep, true), 0).unwrap();
        // period 0 is stamped 0: before the fix an invalid stamp became t = 0, matched the period
        // and was applied
        let bad = crate::stamp_ns(-1, 0);
        assert_eq!(p.command(0, bad, 3.0), CommandEffect::Wait);
        assert_eq!(p.invalid_stamps(), 1);
        assert_eq!(
            p.guard().counters().dropped(),
            0,
            "never offered to the guard"
        );
        let r = p.report();
        assert_eq!(r.get("dropped_invalid_stamp"), Some("1"));
        assert_eq!(r.get("dropped_commands"), Some("1"));
        // nothing was applied: the valid command of the period decides
        assert_eq!(p.command(0, Ok(0), 0.5), CommandEffect::Advance);
        p.advance(0).unwrap();
        assert_eq!(p.current().truth.u_v, 0.5);
    }

    #[test]
    fn lifecycle_arms_on_autostart_and_a_fault_deactivates() {
        let mut p = PlantCore::new(config(Pacing::Lockstep, true), 0).unwrap();
        let t: Vec<_> = p
            .take_transitions()
            .iter()
            .map(|t| (t.from, t.to))
            .collect();
        assert_eq!(
            t,
            vec![
                (lifecycle::UNCONFIGURED, lifecycle::INACTIVE),
                (lifecycle::INACTIVE, lifecycle::ACTIVE)
            ]
        );
        p.set_estop(true, 0);
        assert_eq!(p.lifecycle_state(), lifecycle::INACTIVE);
        assert_eq!(p.report().level, Level::Error);
        // activation is refused while the e-stop is pressed; reset too
        assert!(!p.change_state(0, lifecycle::ACTIVATE, "activate", lifecycle::ACTIVE));
        assert!(p.reset(config(Pacing::Lockstep, true).plant, 0).is_err());
        p.set_estop(false, 0);
        assert!(p.reset(config(Pacing::Lockstep, true).plant, 0).is_ok());
        assert_eq!(p.lifecycle_state(), lifecycle::ACTIVE);
        assert_eq!(p.report().level, Level::Ok);
    }

    #[test]
    fn without_autostart_the_safe_state_holds_until_activated() {
        let mut p = PlantCore::new(config(Pacing::Lockstep, false), 0).unwrap();
        assert_eq!(p.lifecycle_state(), lifecycle::UNCONFIGURED);
        assert_eq!(p.command(0, Ok(0), 2.0), CommandEffect::Advance);
        p.advance(0).unwrap();
        assert_eq!(p.current().truth.u_v, 0.0, "safe state while unconfigured");
        assert!(p.change_state(MS, lifecycle::ACTIVATE, "activate", lifecycle::ACTIVE));
        // commands stamped before arming are stale
        p.command(MS, Ok(0), 2.0);
        assert_eq!(p.guard().counters().dropped_stale, 1);
        p.command(MS, Ok(MS), 2.0);
        p.advance(MS).unwrap();
        assert_eq!(p.current().truth.u_v, 2.0);
    }

    #[test]
    fn reset_stamps_the_fresh_state_with_the_next_period_and_restores_the_initial_state() {
        let mut p = PlantCore::new(config(Pacing::Lockstep, true), 0).unwrap();
        let initial = *p.current();
        for k in 0..20 {
            p.command(0, Ok(k * MS), 3.0);
            p.advance(0).unwrap();
        }
        assert_ne!(
            p.current().truth.chamber_pressure_a_pa,
            initial.truth.chamber_pressure_a_pa
        );
        assert_eq!(p.current().stamp_ns, 20 * MS, "period 20 was published");
        let msg = p.reset(config(Pacing::Lockstep, true).plant, 0).unwrap();
        assert!(msg.contains("active"), "{msg}");
        // the fresh state is period 21's: a copy of period 20's old state still in flight cannot
        // pass for it (issue 11; before, the fresh state kept stamp 20)
        assert_eq!(p.current().stamp_ns, 21 * MS);
        assert_eq!(
            p.current().truth.chamber_pressure_a_pa,
            initial.truth.chamber_pressure_a_pa
        );
        // the answer to period 20's old state comes late: stale (before the re-arm), not applied,
        // and it does not complete the fresh period
        assert_eq!(p.command(0, Ok(20 * MS), 3.0), CommandEffect::Wait);
        assert_eq!(p.guard().counters().dropped_stale, 1);
        assert_eq!(p.command(0, Ok(21 * MS), 0.25), CommandEffect::Advance);
        p.advance(0).unwrap();
        assert_eq!(p.current().truth.u_v, 0.25);
        assert_eq!(p.current().stamp_ns, 22 * MS);
    }

    #[test]
    fn reset_order_deactivates_then_re_arms_at_the_fresh_stamp() {
        let mut p = PlantCore::new(config(Pacing::Lockstep, true), 0).unwrap();
        p.take_transitions();
        p.command(0, Ok(0), 1.0);
        p.advance(0).unwrap();
        p.reset(config(Pacing::Lockstep, true).plant, 0).unwrap();
        let t: Vec<_> = p
            .take_transitions()
            .iter()
            .map(|t| (t.stamp_ns, t.from, t.to))
            .collect();
        assert_eq!(
            t,
            vec![
                (MS, lifecycle::ACTIVE, lifecycle::INACTIVE),
                (2 * MS, lifecycle::INACTIVE, lifecycle::ACTIVE)
            ],
            "disarmed at the old period, re-armed at the fresh one"
        );
    }

    #[test]
    fn a_refused_reset_changes_nothing() {
        let mut p = PlantCore::new(config(Pacing::Lockstep, true), 0).unwrap();
        p.command(0, Ok(0), 1.0);
        p.advance(0).unwrap();
        let before = *p.current();
        let mut bad = config(Pacing::Lockstep, true).plant;
        bad.supply_pressure_pa = f64::NAN;
        assert!(p.reset(bad, 0).is_err());
        assert_eq!(*p.current(), before);
        assert_eq!(p.lifecycle_state(), lifecycle::ACTIVE);
    }

    #[test]
    fn a_live_guard_limit_takes_effect_at_the_next_period() {
        let mut p = PlantCore::new(config(Pacing::Lockstep, true), 0).unwrap();
        p.command(0, Ok(0), 5.0);
        p.advance(0).unwrap();
        assert_eq!(p.current().truth.u_v, 5.0);
        p.set_guard_params(GuardParams {
            valve_command_limit_v: 2.0,
            ..Default::default()
        });
        assert_eq!(p.guard().counters().dropped_out_of_range, 0);
        // the next command above the new limit is refused (counted, not applied)
        p.command(0, Ok(MS), 5.0);
        assert_eq!(p.guard().counters().dropped_out_of_range, 1);
        p.command(0, Ok(MS), 1.5);
        p.advance(0).unwrap();
        assert_eq!(p.current().truth.u_v, 1.5);
    }

    #[test]
    fn realtime_counts_missed_periods_and_latency() {
        let mut p = PlantCore::new(config(Pacing::Realtime, true), 10 * MS).unwrap();
        assert_eq!(p.current().stamp_ns, 10 * MS);
        p.tick(11 * MS, 1).unwrap(); // the first period has no answer to wait for
        p.command(11 * MS + 200_000, Ok(11 * MS), 1.0);
        p.tick(12 * MS, 1).unwrap();
        p.tick(13 * MS, 1).unwrap(); // period stamped 12 ms had no answer
        let r = p.report();
        assert_eq!(r.get("missed_periods"), Some("1"));
        assert_eq!(r.get("latency_p50_us"), Some("200.0"));
    }

    #[test]
    fn realtime_missed_periods_separate_late_commands_from_none() {
        let mut p = PlantCore::new(config(Pacing::Realtime, true), 0).unwrap();
        p.tick(MS, 1).unwrap();
        p.tick(2 * MS, 1).unwrap(); // period 1 ms missed
        p.command(2 * MS + 10, Ok(MS), 1.0); // its command, late (the controller holds: Stop 2)
        p.tick(3 * MS, 1).unwrap(); // period 2 ms missed, never answered
        p.tick(4 * MS, 1).unwrap();
        let r = p.report();
        assert_eq!(r.get("missed_late_command"), Some("1"));
        assert_eq!(r.get("missed_no_command"), Some("1"));
        assert_eq!(r.get("missed_periods"), Some("3"), "period 3 ms is pending");
    }

    #[test]
    fn a_late_tick_simulates_every_elapsed_period_with_the_command_held() {
        let mut late = PlantCore::new(config(Pacing::Realtime, true), 0).unwrap();
        let mut steady = PlantCore::new(config(Pacing::Realtime, true), 0).unwrap();
        for p in [&mut late, &mut steady] {
            p.tick(MS, 1).unwrap();
            p.command(MS, Ok(MS), 2.0);
        }
        // one tick standing for 4 periods against 4 ticks: the same simulated time, no replay
        late.tick(5 * MS, 4).unwrap();
        for k in 2..=5 {
            steady.tick(k * MS, 1).unwrap();
        }
        assert_eq!(late.periods(), 5);
        assert_eq!(
            late.current().truth.chamber_pressure_a_pa.to_bits(),
            steady.current().truth.chamber_pressure_a_pa.to_bits()
        );
        assert_eq!(late.report().get("skipped_ticks"), Some("3"));
        assert_eq!(late.tick(5 * MS, 0).unwrap().stamp_ns, 5 * MS, "0: nothing");
    }

    #[test]
    fn the_plants_own_stall_is_excused_but_a_dead_controller_still_latches() {
        // decision 0010: the shipped 20 ms timeout, a 70 ms stall of the plant itself
        let mut p = PlantCore::new(config(Pacing::Realtime, true), 0).unwrap();
        p.tick(MS, 1).unwrap();
        p.command(MS, Ok(MS), 1.0);
        p.tick(2 * MS, 1).unwrap();
        p.command(2 * MS, Ok(2 * MS), 1.0);
        p.tick(72 * MS, 70).unwrap(); // the plant's loop ran 70 ms late
        assert_eq!(p.guard().latched(), None, "own stall excused");
        assert_eq!(p.report().get("own_stalls_excused"), Some("1"));
        // then no command for more than the timeout of running time: Stop 0
        for k in 73..=100 {
            p.tick(k * MS, 1).unwrap();
        }
        assert!(p.guard().latched().is_some());
        assert_eq!(p.lifecycle_state(), lifecycle::INACTIVE);
    }

    #[test]
    fn a_controllers_controlled_stop_latches_nothing_and_the_next_controller_drives() {
        // decision 0010: the last command (0 V) marked as the controller's last
        let mut p = PlantCore::new(config(Pacing::Realtime, true), 0).unwrap();
        p.tick(MS, 1).unwrap();
        p.command(MS, Ok(MS), 1.0);
        p.tick(2 * MS, 1).unwrap();
        p.command(2 * MS, Ok(2 * MS), 0.0);
        assert!(p.controlled_stop(2 * MS));
        // half a second without commands: no timeout, no missed periods, still armed
        for k in 3..=500 {
            p.tick(k * MS, 1).unwrap();
        }
        assert_eq!(p.guard().latched(), None);
        assert_eq!(p.lifecycle_state(), lifecycle::ACTIVE);
        assert_eq!(p.current().truth.u_v, 0.0, "the safe state");
        let r = p.report();
        assert_eq!(r.get("controlled_stops"), Some("1"));
        assert_eq!(r.get("missed_periods"), Some("0"));
        assert_eq!(r.get("faults"), Some("0"));
        // a marker on a command the guard dropped (from before the stop) does nothing
        p.command(500 * MS, Ok(2 * MS), 0.0);
        assert!(!p.controlled_stop(2 * MS));
        // a restarted controller drives it with no reset
        p.command(500 * MS, Ok(500 * MS), 2.0);
        p.tick(501 * MS, 1).unwrap();
        assert_eq!(p.current().truth.u_v, 2.0);
        // and a timeout after that is a fault again (Stop 0)
        for k in 502..=530 {
            p.tick(k * MS, 1).unwrap();
        }
        assert!(p.guard().latched().is_some());
    }

    #[test]
    fn the_lowest_pressure_and_cavitation_are_reported() {
        let mut p = PlantCore::new(config(Pacing::Lockstep, true), 0).unwrap();
        for k in 0..5 {
            p.command(0, Ok(k * MS), 0.0);
            p.advance(0).unwrap();
        }
        let r = p.report();
        let min: f64 = r.get("min_pressure_pa").unwrap().parse().unwrap();
        assert!(min.is_finite() && min > 0.0, "{min}");
        assert_eq!(r.get("cavitation_periods"), Some("0"));
        // drained: no period since the last report
        assert_eq!(p.report().get("min_pressure_pa"), Some("NaN"));
    }
}
