//! The scenario node's behaviour without DDS and without async: [`ScenarioCore`].
//!
//! The scenario runs a list of [`RunPlan`]s (the experiment matrix) on the node graph. For each run
//! the core says how to prepare the graph ([`Prepare`]: the other nodes' parameters, dropping the
//! old state, the reset order: controllers before the plant, so that none answers the fresh state
//! with an old integrator), which joint states belong to the run (the stamps above the floor taken
//! before the resets), the reference of each period ([`ReferenceOut`]; in lockstep period k+1's is
//! sent as soon as period k's state is seen, so the scenario is off the loop's critical path,
//! decision 0016), when the run is complete (every recorded topic has one sample per period, or a
//! realtime grace time has passed), which samples were lost, and the [`Event`]s for `/diagnostics`
//! and the log. The node (`nodes/scenario`) is its shell: service calls, subscriptions, publishers,
//! the recording. Stamps are integer nanoseconds given by the caller and the clock is an `Instant`
//! passed in, so every rule is unit-tested with values written in the test.

use limbact_cores::{Pacing, StampNs};
use limbact_experiments::{ExperimentSpec, LoopKind};
use std::collections::BTreeSet;
use std::time::{Duration, Instant};

/// Lockstep: samples still missing this long after the run's last period are named (they usually
/// come with the writer's next heartbeat).
pub const LOCKSTEP_REPAIR_NOTE: Duration = Duration::from_millis(500);
/// Realtime: how long the stragglers of the last period are waited for; losses are reported.
pub const REALTIME_GRACE: Duration = Duration::from_millis(500);
/// Realtime: after the plant's reset, let every in-flight message of the old state arrive and be
/// dropped (the wall clock runs on).
pub const SETTLE_AFTER_RESET: Duration = Duration::from_millis(150);

/// The nodes the scenario configures and resets (names relative to its namespace).
pub const PLANT: &str = "plant_sim";
pub const TORQUE_CONTROLLER: &str = "torque_controller";
pub const POSITION_CONTROLLER: &str = "position_controller";

/// The topics a run records, one sample per controller period each.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Recorded {
    JointStates,
    ChamberA,
    ChamberB,
    Supply,
    Hydraulic,
    Valve,
    TorqueReference,
    PositionReference,
    TorqueState,
    PositionState,
    Clock,
}

impl Recorded {
    pub const ALL: [Recorded; 11] = [
        Recorded::JointStates,
        Recorded::ChamberA,
        Recorded::ChamberB,
        Recorded::Supply,
        Recorded::Hydraulic,
        Recorded::Valve,
        Recorded::TorqueReference,
        Recorded::PositionReference,
        Recorded::TorqueState,
        Recorded::PositionState,
        Recorded::Clock,
    ];

    /// The topic name relative to the graph's namespace (`/clock` is absolute).
    pub fn topic(self) -> &'static str {
        match self {
            Recorded::JointStates => "joint_states",
            Recorded::ChamberA => "chamber_a/pressure",
            Recorded::ChamberB => "chamber_b/pressure",
            Recorded::Supply => "supply/pressure",
            Recorded::Hydraulic => "hydraulic_state",
            Recorded::Valve => "valve_command",
            Recorded::TorqueReference => "torque_reference",
            Recorded::PositionReference => "position_reference",
            Recorded::TorqueState => "torque_controller/state",
            Recorded::PositionState => "position_controller/state",
            Recorded::Clock => "/clock",
        }
    }

    /// The reference topic of a loop.
    pub fn reference_of(kind: LoopKind) -> Recorded {
        match kind {
            LoopKind::Torque => Recorded::TorqueReference,
            LoopKind::Position => Recorded::PositionReference,
        }
    }

    /// `/clock` is best effort by ROS convention: counted, never required.
    fn required_when_present(self) -> bool {
        self != Recorded::Clock
    }
}

/// String parameters of one node, set in one `SetParameters` request.
#[derive(Debug, Clone, PartialEq)]
pub struct ParameterSet {
    pub node: &'static str,
    pub values: Vec<(&'static str, String)>,
}

/// What the other nodes must be set to for one run (the parameter spellings).
#[derive(Debug, Clone, PartialEq)]
pub struct NodeSettings {
    pub mechanics: String,
    pub load: String,
    pub torque_mode: String,
    pub position_mode: String,
}

impl NodeSettings {
    /// The requests, in the order they are made.
    pub fn parameter_sets(&self) -> Vec<ParameterSet> {
        vec![
            ParameterSet {
                node: PLANT,
                values: vec![
                    ("mechanics", self.mechanics.clone()),
                    ("load", self.load.clone()),
                ],
            },
            ParameterSet {
                node: TORQUE_CONTROLLER,
                values: vec![("mode", self.torque_mode.clone())],
            },
            ParameterSet {
                node: POSITION_CONTROLLER,
                values: vec![("mode", self.position_mode.clone())],
            },
        ]
    }
}

/// One run of the scenario: an experiment, its length in controller periods and the settings of
/// the other nodes.
#[derive(Debug, Clone, PartialEq)]
pub struct RunPlan {
    pub spec: ExperimentSpec,
    pub periods: usize,
    pub settings: NodeSettings,
}

/// One step of preparing a run, done by the shell in the order given.
#[derive(Debug, Clone, PartialEq)]
pub enum Prepare {
    SetParameters(ParameterSet),
    /// Take everything queued and throw it away (the old state); hand the stamps taken to
    /// [`ScenarioCore::drained`]: their newest is the floor of the run.
    DropOldState,
    /// `~/reset` of a node; a refusal fails the run.
    Reset(&'static str),
    /// Realtime: wait this long, then take and throw away what is queued (hand it to
    /// [`ScenarioCore::drained`] as well).
    Settle(Duration),
}

/// The scenario's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScenarioConfig {
    pub pacing: Pacing,
    /// the controllers' period T, ns
    pub period_ns: u64,
    /// give up when the graph makes no progress for this long
    pub stall_timeout: Duration,
    /// lockstep: send period k+1's reference when period k's state is seen (decision 0016)
    pub send_ahead: bool,
}

/// A reference to publish, stamped with the period it is for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceOut {
    /// the period of the run (0 = first)
    pub k: usize,
    pub stamp_ns: StampNs,
    pub kind: LoopKind,
    /// N·m (torque) or rad (position)
    pub value: f64,
    /// N·m/s (torque) or rad/s (position)
    pub rate: f64,
}

/// What the shell does with a `joint_states` it took.
#[derive(Debug, Clone, PartialEq)]
pub struct StateSeen {
    /// whether it is one of the run's periods (to be recorded)
    pub record: bool,
    /// references to publish now, in order
    pub references: Vec<ReferenceOut>,
}

impl StateSeen {
    fn ignored() -> Self {
        Self {
            record: false,
            references: Vec::new(),
        }
    }
}

/// What happened, for `/diagnostics` and the log.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// run `index` of the plan (`id`, `periods` controller periods) starts being prepared
    Started {
        index: usize,
        id: String,
        periods: usize,
    },
    /// `done` periods of the run are answered (every 100 and at the last)
    Progress { index: usize, done: usize },
    /// lockstep: samples still missing [`LOCKSTEP_REPAIR_NOTE`] after the last period
    SamplesLate { id: String, missing: String },
    /// the last samples of a run arrived `after` its last period (reported when later than
    /// [`LOCKSTEP_REPAIR_NOTE`] or when they were late)
    ArrivedLate {
        id: String,
        after: Duration,
        missing_before: Option<String>,
    },
}

/// The periods of one topic without a sample.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicLoss {
    pub topic: Recorded,
    /// periods of the run (0 = first) without a sample
    pub periods: Vec<usize>,
}

/// A run that ended.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOutcome {
    pub index: usize,
    /// stamp of each period, in order
    pub stamps: Vec<StampNs>,
    /// topics with periods lost (only realtime may end with any)
    pub lost: Vec<TopicLoss>,
}

impl RunOutcome {
    pub fn samples_lost(&self) -> usize {
        self.lost.iter().map(|l| l.periods.len()).sum()
    }
}

/// Whether the current run goes on.
#[derive(Debug, Clone, PartialEq)]
pub enum RunStatus {
    Running,
    Complete(RunOutcome),
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    #[error("joint_states stamp {stamp_ns} ns is not on the period grid of the run (T = {period_ns} ns)")]
    OffGrid { stamp_ns: StampNs, period_ns: u64 },
    #[error(
        "{id}: the plant skipped from period {from} to {to}: is another reference source running?"
    )]
    Skipped { id: String, from: usize, to: usize },
    #[error("{id}: the graph stalled at period {at} of {periods} (no new plant period for {timeout:?}); are plant_sim, torque_controller and position_controller running with time_mode {pacing:?}?")]
    Stalled {
        id: String,
        at: usize,
        periods: usize,
        timeout: Duration,
        pacing: Pacing,
    },
    #[error("{id}: samples of the last periods still missing {timeout:?} after the run ended: {missing}")]
    SamplesMissing {
        id: String,
        timeout: Duration,
        missing: String,
    },
    #[error("no run is in progress (call start and begin first)")]
    NoRun,
}

struct Run {
    index: usize,
    /// lockstep: the stamp of period k is first + k·T
    first: Option<StampNs>,
    /// the stamp of each period whose state was seen (and whose reference was published)
    answered: Vec<StampNs>,
    /// references sent for the periods below this
    sent: usize,
    recorded: Vec<BTreeSet<StampNs>>,
    last_progress: Instant,
    finished_at: Option<Instant>,
    late_note: Option<String>,
}

/// The scenario's sequencing and per-period behaviour (see the crate documentation).
pub struct ScenarioCore {
    config: ScenarioConfig,
    plans: Vec<RunPlan>,
    next: usize,
    /// the newest plant stamp seen before the last reset: the plant stamps its fresh state after a
    /// reset later than anything it published before, so a run's periods are the stamps above it
    floor_ns: Option<StampNs>,
    /// the newest plant stamp seen so far
    newest_ns: Option<StampNs>,
    /// what the last drop took, per topic (explains a lost sample)
    drained: Vec<(Recorded, Vec<StampNs>)>,
    run: Option<Run>,
    events: Vec<Event>,
}

impl ScenarioCore {
    pub fn new(config: ScenarioConfig, plans: Vec<RunPlan>) -> Self {
        Self {
            config,
            plans,
            next: 0,
            floor_ns: None,
            newest_ns: None,
            drained: Vec::new(),
            run: None,
            events: Vec::new(),
        }
    }

    pub fn config(&self) -> &ScenarioConfig {
        &self.config
    }
    pub fn plans(&self) -> &[RunPlan] {
        &self.plans
    }
    /// Total controller periods of the plan.
    pub fn total_periods(&self) -> u64 {
        self.plans.iter().map(|p| p.periods as u64).sum()
    }
    pub fn take_events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.events)
    }

    /// Lockstep sends references ahead only when asked and when the stamps are on a known grid.
    fn sends_ahead(&self) -> bool {
        self.config.send_ahead && self.config.pacing == Pacing::Lockstep
    }

    fn see(&mut self, stamp: StampNs) {
        self.newest_ns = Some(self.newest_ns.map_or(stamp, |n| n.max(stamp)));
    }

    /// A plant stamp seen outside a run (waiting for the plant).
    pub fn plant_seen(&mut self, stamp: StampNs) {
        self.see(stamp);
    }

    /// The next run of the plan and how to prepare the graph for it; `None` when every run is done.
    /// A run still in progress is abandoned.
    pub fn start(&mut self) -> Option<(usize, Vec<Prepare>)> {
        let index = self.next;
        let plan = self.plans.get(index)?;
        self.next += 1;
        self.run = None;
        self.events.push(Event::Started {
            index,
            id: plan.spec.id.clone(),
            periods: plan.periods,
        });
        let mut steps: Vec<Prepare> = plan
            .settings
            .parameter_sets()
            .into_iter()
            .map(Prepare::SetParameters)
            .collect();
        // what is queued now is the old state: thrown away, its newest stamp is the floor
        steps.push(Prepare::DropOldState);
        // controllers first, so that none answers the fresh state with an old integrator; each
        // controller's reset also drops the references it holds for later periods
        steps.push(Prepare::Reset(TORQUE_CONTROLLER));
        steps.push(Prepare::Reset(POSITION_CONTROLLER));
        steps.push(Prepare::Reset(PLANT));
        if self.config.pacing == Pacing::Realtime {
            steps.push(Prepare::Settle(SETTLE_AFTER_RESET));
        }
        // lockstep: nothing after the reset is dropped; the samples of the fresh state are told
        // from copies of the old one by their stamps (the plant's reset moves to the next period),
        // so a drop cannot take half of a period's topics (the lost samples of issue 11)
        Some((index, steps))
    }

    /// What a [`Prepare::DropOldState`] or [`Prepare::Settle`] step took, per topic.
    pub fn drained(&mut self, step: &Prepare, taken: Vec<(Recorded, Vec<StampNs>)>) {
        for (_, stamps) in &taken {
            for s in stamps {
                self.see(*s);
            }
        }
        if *step == Prepare::DropOldState {
            self.floor_ns = self.newest_ns;
        }
        self.drained = taken;
    }

    /// The graph is prepared: the run's periods start with the next fresh state.
    pub fn begin(&mut self, now: Instant) -> Result<(), ScenarioError> {
        let index = self.next.checked_sub(1).ok_or(ScenarioError::NoRun)?;
        self.run = Some(Run {
            index,
            first: None,
            answered: Vec::new(),
            sent: 0,
            recorded: vec![BTreeSet::new(); Recorded::ALL.len()],
            last_progress: now,
            finished_at: None,
            late_note: None,
        });
        Ok(())
    }

    fn reference(period_ns: u64, plan: &RunPlan, k: usize, stamp_ns: StampNs) -> ReferenceOut {
        // t_k = k·T, the same expression as the in-process loop's
        let t = k as f64 * period_ns as f64 * 1e-9;
        ReferenceOut {
            k,
            stamp_ns,
            kind: plan.spec.loop_kind,
            value: plan.spec.reference.value(t),
            rate: plan.spec.reference.rate(t),
        }
    }

    /// A `joint_states` stamped `stamp_ns` taken off the wire during a run.
    pub fn joint_state(
        &mut self,
        stamp_ns: StampNs,
        now: Instant,
    ) -> Result<StateSeen, ScenarioError> {
        let pacing = self.config.pacing;
        let period_ns = self.config.period_ns;
        let ahead = self.sends_ahead();
        let floor = self.floor_ns;
        let run = self.run.as_mut().ok_or(ScenarioError::NoRun)?;
        let plan = &self.plans[run.index];
        if floor.is_some_and(|f| stamp_ns <= f) {
            return Ok(StateSeen::ignored()); // a copy of the state before the reset
        }
        self.newest_ns = Some(self.newest_ns.map_or(stamp_ns, |n| n.max(stamp_ns)));
        let first = *run.first.get_or_insert(stamp_ns);
        if stamp_ns < first {
            return Ok(StateSeen::ignored());
        }
        let k = match pacing {
            Pacing::Lockstep => {
                let d = stamp_ns - first;
                if !d.is_multiple_of(period_ns) {
                    return Err(ScenarioError::OffGrid {
                        stamp_ns,
                        period_ns,
                    });
                }
                (d / period_ns) as usize
            }
            Pacing::Realtime => match run.answered.last() {
                Some(last) if *last == stamp_ns => run.answered.len() - 1,
                Some(last) if *last > stamp_ns => return Ok(StateSeen::ignored()),
                _ => run.answered.len(),
            },
        };
        if k >= plan.periods {
            if run.finished_at.is_none() {
                run.finished_at = Some(now);
            }
            return Ok(StateSeen::ignored());
        }
        let mut wanted: Vec<(usize, StampNs)> = Vec::new();
        if k == run.answered.len() {
            run.answered.push(stamp_ns);
            run.last_progress = now;
            if run.sent <= k {
                wanted.push((k, stamp_ns));
            }
            if ahead && k + 1 < plan.periods && run.sent <= k + 1 {
                wanted.push((k + 1, stamp_ns + period_ns));
            }
            if k % 100 == 99 || k + 1 == plan.periods {
                self.events.push(Event::Progress {
                    index: run.index,
                    done: k + 1,
                });
            }
            if pacing == Pacing::Realtime && k + 1 == plan.periods {
                run.finished_at = Some(now);
            }
        } else if k < run.answered.len() {
            // the plant re-published a period: its reference may have been lost
            wanted.push((k, stamp_ns));
        } else {
            return Err(ScenarioError::Skipped {
                id: plan.spec.id.clone(),
                from: run.answered.len(),
                to: k,
            });
        }
        run.recorded[Recorded::JointStates as usize].insert(stamp_ns);
        let reference_topic = Recorded::reference_of(plan.spec.loop_kind) as usize;
        let mut references = Vec::with_capacity(wanted.len());
        for (k, stamp) in wanted {
            run.sent = run.sent.max(k + 1);
            run.recorded[reference_topic].insert(stamp);
            references.push(Self::reference(period_ns, plan, k, stamp));
        }
        Ok(StateSeen {
            record: true,
            references,
        })
    }

    /// A sample of `topic` stamped `stamp_ns` was recorded (its first copy counts).
    pub fn recorded(&mut self, topic: Recorded, stamp_ns: StampNs) {
        if let Some(run) = self.run.as_mut() {
            run.recorded[topic as usize].insert(stamp_ns);
        }
    }

    /// The periods of the current run so far, by stamp.
    pub fn stamps(&self) -> &[StampNs] {
        self.run.as_ref().map_or(&[], |r| &r.answered)
    }

    /// Per topic, the periods of the current run without a sample: every topic that carried a
    /// sample in this run must carry one per period (`/clock` is not required); the plant state,
    /// hydraulic state, valve command and the run's reference always.
    pub fn missing(&self) -> Vec<TopicLoss> {
        let Some(run) = self.run.as_ref() else {
            return Vec::new();
        };
        let kind = self.plans[run.index].spec.loop_kind;
        let always = [
            Recorded::JointStates,
            Recorded::Hydraulic,
            Recorded::Valve,
            Recorded::reference_of(kind),
        ];
        let mut out = Vec::new();
        for topic in Recorded::ALL {
            if !topic.required_when_present() {
                continue;
            }
            let set = &run.recorded[topic as usize];
            let periods: Vec<usize> = run
                .answered
                .iter()
                .enumerate()
                .filter(|(_, s)| !set.contains(s))
                .map(|(k, _)| k)
                .collect();
            let present = periods.len() < run.answered.len();
            if !periods.is_empty() && (present || always.contains(&topic)) {
                out.push(TopicLoss { topic, periods });
            }
        }
        out
    }

    /// Which periods each incomplete topic lacks, and whether the drop before the run took them.
    pub fn explain_missing(&self) -> String {
        let Some(run) = self.run.as_ref() else {
            return "no run".into();
        };
        let first = run.answered.first().copied().unwrap_or(0);
        let mut out = Vec::new();
        for loss in self.missing() {
            let drained: &[StampNs] = self
                .drained
                .iter()
                .find(|(t, _)| *t == loss.topic)
                .map_or(&[], |(_, d)| d.as_slice());
            let detail: Vec<String> = loss
                .periods
                .iter()
                .take(5)
                .map(|k| {
                    let s = run.answered[*k];
                    let why = if drained.contains(&s) {
                        ", taken and thrown away by the drop before the run"
                    } else {
                        ""
                    };
                    format!("k={k} (stamp {s} ns{why})")
                })
                .collect();
            out.push(format!(
                "{} lacks {} of {} periods: {}",
                loss.topic.topic(),
                loss.periods.len(),
                run.answered.len(),
                detail.join(", ")
            ));
        }
        let drained: Vec<String> = self
            .drained
            .iter()
            .map(|(t, d)| {
                let rel: Vec<i64> = d.iter().map(|s| s.wrapping_sub(first) as i64).collect();
                format!("{}: {rel:?}", t.topic())
            })
            .collect();
        format!(
            "{}; the drop before the run took (stamps relative to the run's first): {}",
            out.join("; "),
            drained.join(", ")
        )
    }

    /// Whether the current run is complete, still running, or failed (a stall, or lockstep samples
    /// missing for longer than the stall timeout).
    pub fn poll(&mut self, now: Instant) -> Result<RunStatus, ScenarioError> {
        let Some(run) = self.run.as_ref() else {
            return Err(ScenarioError::NoRun);
        };
        let plan = &self.plans[run.index];
        let timeout = self.config.stall_timeout;
        if let Some(at) = run.finished_at {
            let after = now.saturating_duration_since(at);
            let all_in = run.answered.len() == plan.periods && self.missing().is_empty();
            if all_in {
                if run.late_note.is_some() || after > LOCKSTEP_REPAIR_NOTE {
                    self.events.push(Event::ArrivedLate {
                        id: plan.spec.id.clone(),
                        after,
                        missing_before: run.late_note.clone(),
                    });
                }
                return Ok(RunStatus::Complete(self.finish(Vec::new())));
            }
            match self.config.pacing {
                // stragglers of the last period: a short grace time, losses are reported
                Pacing::Realtime if after > REALTIME_GRACE => {
                    let lost = self.missing();
                    return Ok(RunStatus::Complete(self.finish(lost)));
                }
                // no sample may be lost: a reliable sample lost on the wire comes back with the
                // writer's next heartbeat (up to 1 s in rustdds); wait for it
                Pacing::Lockstep if after > timeout => {
                    return Err(ScenarioError::SamplesMissing {
                        id: plan.spec.id.clone(),
                        timeout,
                        missing: self.explain_missing(),
                    });
                }
                Pacing::Lockstep if run.late_note.is_none() && after > LOCKSTEP_REPAIR_NOTE => {
                    let missing = self.explain_missing();
                    self.events.push(Event::SamplesLate {
                        id: plan.spec.id.clone(),
                        missing: missing.clone(),
                    });
                    if let Some(run) = self.run.as_mut() {
                        run.late_note = Some(missing);
                    }
                }
                _ => {}
            }
            // every period is answered: only the stragglers are waited for (above)
            return Ok(RunStatus::Running);
        }
        if now.saturating_duration_since(run.last_progress) > timeout {
            return Err(ScenarioError::Stalled {
                id: plan.spec.id.clone(),
                at: run.answered.len(),
                periods: plan.periods,
                timeout,
                pacing: self.config.pacing,
            });
        }
        Ok(RunStatus::Running)
    }

    fn finish(&mut self, lost: Vec<TopicLoss>) -> RunOutcome {
        let run = self.run.take().expect("finish is called with a run");
        RunOutcome {
            index: run.index,
            stamps: run.answered,
            lost,
        }
    }
}

#[cfg(test)]
mod tests;
