//! The diagnostic experiments `D-<condition>-<family>` on the node graph (issue 16): the same trials
//! as the in-process study (`limbact_experiments::diagnostic`: the transparent reach, the baselines,
//! the perturbed repetitions of [`trial_plans`]), run by `plant_sim` with `load: arm` and
//! `diagnostic_controller`, and analysed by the same code ([`analyse`]).
//!
//! Per family the scenario sets `diagnostic_controller`'s parameters (the family, the study's gains,
//! the torque loop of `torque_controller`'s parameters); per trial it sets the plant's `mechanics`,
//! `load: arm` and every `arm.*` value (the trial's sensor seed included), resets the diagnostic
//! controller and then the plant, and in lockstep publishes the `diagnostic_command` of period k
//! (from [`TrialCommands`], with the encoder's q_load of that period) when it sees the plant's
//! `joint_states` of period k (again when the plant re-publishes it). It records `joint_states`,
//! `interaction_torque`, `arm_state`, `valve_command` and `diagnostic_controller/state` per period;
//! a trial ends when every topic has every period. Lockstep only: the trials must be the same
//! periods as in-process, which the wall clock cannot promise.

use crate::graph::{Graph, Waits};
use anyhow::{anyhow, bail, Context};
use limbact_control::{DiagnosticControllerParams, DiagnosticFamily};
use limbact_experiments::diagnostic::{
    analyse, plant_for, trial_periods, trial_plans, Condition, StudyConfig, StudyRun,
    TrialCommands, TrialPlan, TrialSample,
};
use limbact_experiments::Setup;
use limbact_msgs::limbact_interfaces::{
    ArmState, DiagnosticCommand, DiagnosticControllerState, InteractionTorque, ValveCommand,
};
use limbact_msgs::rcl_interfaces::{parameter_type, Parameter, ParameterValue};
use limbact_msgs::sensor_msgs::JointState;
use limbact_msgs::std_msgs::Header;
use limbact_node::convert::{joint_feedback, JointNames};
use limbact_node::runner::diagnostic::command_message;
use limbact_node::stamps::{ns_from_time, time_from_ns};
use limbact_node::{topics, TimeMode};
use ros2_client::{Publisher, Subscription};
use serde_json::Value;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

const NODE: &str = "diagnostic_controller";

fn stamp_ns(t: &limbact_msgs::builtin_interfaces::Time) -> u64 {
    ns_from_time(t).unwrap_or(0)
}

/// The parameters of a serialized struct as ROS parameters (dotted names), leaving out `skip`.
pub fn parameters_of(prefix: &str, v: &Value, skip: &[&str], out: &mut Vec<Parameter>) {
    let value = |type_, f: &dyn Fn(&mut ParameterValue)| {
        let mut p = ParameterValue {
            type_,
            ..Default::default()
        };
        f(&mut p);
        p
    };
    let pv = match v {
        Value::Object(m) => {
            for (k, v) in m {
                let name = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                parameters_of(&name, v, skip, out);
            }
            return;
        }
        _ if skip.contains(&prefix) => return,
        Value::Bool(b) => value(parameter_type::BOOL, &|p| p.bool_value = *b),
        Value::String(s) => value(parameter_type::STRING, &|p| p.string_value = s.clone()),
        Value::Number(n) => match (n.as_i64(), n.as_f64()) {
            (Some(i), _) if !n.is_f64() => value(parameter_type::INTEGER, &|p| p.integer_value = i),
            (_, Some(f)) => value(parameter_type::DOUBLE, &|p| p.double_value = f),
            _ => return,
        },
        // arrays and nulls are not among these parameters
        _ => return,
    };
    out.push(Parameter {
        name: prefix.to_string(),
        value: pv,
    });
}

/// The recorder of the diagnostic trials.
pub struct DiagnosticGraph {
    joints: Subscription<JointState>,
    interaction: Subscription<InteractionTorque>,
    arm: Subscription<ArmState>,
    valve: Subscription<ValveCommand>,
    state: Subscription<DiagnosticControllerState>,
    command_out: Publisher<DiagnosticCommand>,
    names: JointNames,
    period_ns: u64,
    stall_timeout: Duration,
    /// newest plant stamp seen: the fresh state after a reset is stamped later
    newest_ns: Option<u64>,
    /// the plant's period expected next (the one after the last trial's last period)
    expect_ns: Option<u64>,
    /// how to wait (the scenario's)
    waits: Waits,
}

#[derive(Default)]
struct Trial {
    joints: BTreeMap<u64, JointState>,
    interaction: BTreeMap<u64, f64>,
    arm: BTreeMap<u64, ArmState>,
    valve: BTreeMap<u64, f64>,
    state: BTreeMap<u64, DiagnosticControllerState>,
}

impl DiagnosticGraph {
    pub fn new(graph: &mut Graph, period_ns: u64, stall_timeout: Duration) -> anyhow::Result<Self> {
        let rec = TimeMode::Lockstep.recorder_qos();
        let waits = graph.waits();
        let node = graph.ros_node();
        Ok(Self {
            joints: node.subscription(topics::JOINT_STATES, rec)?,
            interaction: node.subscription(topics::INTERACTION_TORQUE, rec)?,
            arm: node.subscription(topics::ARM_STATE, rec)?,
            valve: node.subscription(topics::VALVE_COMMAND, rec)?,
            state: node.subscription(topics::DIAGNOSTIC_CONTROLLER_STATE, rec)?,
            command_out: node.publisher(
                topics::DIAGNOSTIC_COMMAND,
                TimeMode::Lockstep.stream_publisher_qos(),
            )?,
            names: JointNames::with_prefix("elbow_"),
            period_ns,
            stall_timeout,
            newest_ns: None,
            expect_ns: None,
            waits,
        })
    }

    fn see(&mut self, stamp: u64) {
        self.newest_ns = Some(self.newest_ns.map_or(stamp, |n| n.max(stamp)));
    }

    /// Takes everything queued; returns when the plant's current state has been seen (the one after
    /// the last trial, or any state the first time), so that nothing older can pass for fresh.
    fn settle(&mut self) -> anyhow::Result<()> {
        let start = Instant::now();
        loop {
            while let Ok(Some((js, _))) = self.joints.take() {
                self.see(stamp_ns(&js.header.stamp));
            }
            while let Ok(Some(_)) = self.interaction.take() {}
            while let Ok(Some(_)) = self.arm.take() {}
            while let Ok(Some(_)) = self.valve.take() {}
            while let Ok(Some(_)) = self.state.take() {}
            let seen = match (self.newest_ns, self.expect_ns) {
                (Some(n), Some(e)) => n >= e,
                (Some(_), None) => true,
                (None, _) => false,
            };
            if seen {
                return Ok(());
            }
            if start.elapsed() > self.stall_timeout {
                bail!(
                    "no joint_states from plant_sim for {:?} (expected the period after the last trial)",
                    self.stall_timeout
                );
            }
            self.waits.pause(Duration::from_millis(2));
        }
    }

    /// Sets `diagnostic_controller` for a family.
    pub fn configure(
        &mut self,
        graph: &mut Graph,
        family: DiagnosticFamily,
        config: &StudyConfig,
    ) -> anyhow::Result<()> {
        let params = DiagnosticControllerParams {
            family,
            gains: config.gains.clone(),
            torque_loop: config.torque.clone(),
        };
        let mut list = Vec::new();
        // period_s is read-only (and checked equal to the scenario's period at the start)
        parameters_of(
            "",
            &serde_json::to_value(&params)?,
            &["torque_loop.period_s"],
            &mut list,
        );
        graph
            .set_parameter_values(NODE, list)
            .context("is diagnostic_controller running in this namespace?")
    }

    /// Sets the plant for one trial and resets the diagnostic controller, then the plant.
    fn prepare(
        &mut self,
        graph: &mut Graph,
        setup: &Setup,
        family: DiagnosticFamily,
        condition: &Condition,
        plan: &TrialPlan,
    ) -> anyhow::Result<()> {
        let mut arm = condition.arm.clone();
        arm.torque_sensor_seed = plan.sensor_seed;
        let plant = plant_for(family, &setup.plant, &arm);
        let mut list = Vec::new();
        parameters_of("arm", &serde_json::to_value(&plant.arm)?, &[], &mut list);
        parameters_of(
            "mechanics",
            &serde_json::to_value(plant.mechanics)?,
            &[],
            &mut list,
        );
        parameters_of("load", &serde_json::to_value(plant.load)?, &[], &mut list);
        graph.set_parameter_values("plant_sim", list)?;
        self.settle()?;
        graph.reset(NODE)?;
        graph.reset("plant_sim")?;
        Ok(())
    }

    fn publish(&self, command: &DiagnosticCommand) -> anyhow::Result<()> {
        self.command_out
            .publish(command.clone())
            .map_err(|e| anyhow!("publishing diagnostic_command: {e:?}"))
    }

    fn collect(&mut self, trial: &mut Trial) -> bool {
        let mut busy = false;
        while let Ok(Some((m, _))) = self.interaction.take() {
            busy = true;
            trial
                .interaction
                .insert(stamp_ns(&m.header.stamp), m.torque_nm);
        }
        while let Ok(Some((m, _))) = self.arm.take() {
            busy = true;
            trial.arm.insert(stamp_ns(&m.header.stamp), m);
        }
        while let Ok(Some((m, _))) = self.valve.take() {
            busy = true;
            trial.valve.insert(stamp_ns(&m.header.stamp), m.u_v);
        }
        while let Ok(Some((m, _))) = self.state.take() {
            busy = true;
            trial.state.insert(stamp_ns(&m.header.stamp), m);
        }
        busy
    }

    /// Runs one trial of `n` periods (after [`Self::prepare`]) and returns its samples.
    fn run_trial(
        &mut self,
        mut commands: TrialCommands,
        n: usize,
        period_s: f64,
        id: &str,
    ) -> anyhow::Result<Vec<TrialSample>> {
        let floor = self.newest_ns;
        let mut trial = Trial::default();
        let mut first: Option<u64> = None;
        let mut sent: Vec<(u64, DiagnosticCommand, f64, bool)> = Vec::with_capacity(n);
        let mut last_progress = Instant::now();
        loop {
            let mut busy = false;
            while let Ok(Some((js, _))) = self.joints.take() {
                busy = true;
                let stamp = stamp_ns(&js.header.stamp);
                self.see(stamp);
                if floor.is_some_and(|f| stamp <= f) {
                    continue; // a copy of the state before the reset
                }
                let first = *first.get_or_insert(stamp);
                if stamp < first {
                    continue;
                }
                let d = stamp - first;
                if !d.is_multiple_of(self.period_ns) {
                    bail!("{id}: joint_states stamp {stamp} ns is not on the period grid of the trial");
                }
                let k = (d / self.period_ns) as usize;
                if k >= n {
                    continue;
                }
                if k == sent.len() {
                    let fb = joint_feedback(&js, &self.names)
                        .map_err(|e| anyhow!("{id}: joint_states of period {k}: {e}"))?;
                    let c = commands.at(k as f64 * period_s, fb.q_load_rad);
                    let m = command_message(&c.command, Header::new(time_from_ns(stamp), ""));
                    self.publish(&m)?;
                    sent.push((stamp, m, c.q_reference_rad, c.tracking));
                    trial.joints.insert(stamp, js);
                    last_progress = Instant::now();
                } else if k < sent.len() {
                    // the plant re-published a period: its command may have been lost
                    let m = sent[k].1.clone();
                    self.publish(&m)?;
                } else {
                    bail!("{id}: the plant skipped from period {} to {k}: is another command source running?", sent.len());
                }
            }
            if self.collect(&mut trial) {
                busy = true;
            }
            if sent.len() == n {
                let stamps = sent.iter().map(|s| s.0);
                let complete = stamps.clone().all(|s| {
                    trial.interaction.contains_key(&s)
                        && trial.arm.contains_key(&s)
                        && trial.valve.contains_key(&s)
                        && trial.state.contains_key(&s)
                });
                if complete {
                    break;
                }
            }
            if last_progress.elapsed() > self.stall_timeout {
                bail!(
                    "{id}: the graph stalled at period {} of {n} (no new plant period for {:?}); are plant_sim (lockstep) and diagnostic_controller running? received: {} interaction_torque, {} arm_state, {} valve_command, {} diagnostic_controller/state",
                    sent.len(),
                    self.stall_timeout,
                    trial.interaction.len(),
                    trial.arm.len(),
                    trial.valve.len(),
                    trial.state.len()
                );
            }
            if !busy {
                self.waits.pause(Duration::from_micros(20));
            }
        }
        self.expect_ns = sent.last().map(|s| s.0 + self.period_ns);
        sent.iter()
            .enumerate()
            .map(|(k, (stamp, _, q_ref, tracking))| {
                let missing = |what: &str| anyhow!("{id}: {what} of period {k} missing");
                let js = &trial.joints[stamp];
                let fb = joint_feedback(js, &self.names)
                    .map_err(|e| anyhow!("{id}: joint_states of period {k}: {e}"))?;
                let arm = trial.arm.get(stamp).ok_or_else(|| missing("arm_state"))?;
                let state = trial
                    .state
                    .get(stamp)
                    .ok_or_else(|| missing("diagnostic_controller/state"))?;
                Ok(TrialSample {
                    t_s: k as f64 * period_s,
                    q_measured_rad: fb.q_load_rad,
                    torque_interaction_measured_nm: *trial
                        .interaction
                        .get(stamp)
                        .ok_or_else(|| missing("interaction_torque"))?,
                    q_rad: arm.position_rad,
                    torque_interaction_nm: arm.interaction_torque_nm,
                    equilibrium_rad: arm.equilibrium_rad,
                    q_reference_rad: *q_ref,
                    tracking: *tracking,
                    torque_reference_nm: state.torque_reference_nm,
                    u_v: *trial
                        .valve
                        .get(stamp)
                        .ok_or_else(|| missing("valve_command"))?,
                })
            })
            .collect()
    }
}

/// [`limbact_experiments::diagnostic::run_study`] on the node graph: every family under every
/// condition (the relaxed arm only with `nominal_only`), the same trials, the same analysis.
/// `timing`: the controller period in ns and the stall timeout.
pub fn run_study_on_graph(
    graph: &mut Graph,
    (period_ns, stall_timeout): (u64, Duration),
    setup: &Setup,
    config: &StudyConfig,
    families: &[DiagnosticFamily],
    nominal_only: bool,
    mut progress: impl FnMut(&Condition, DiagnosticFamily),
) -> anyhow::Result<Vec<StudyRun>> {
    config.validate()?;
    let mut setup = setup.clone();
    setup.torque = config.torque.clone();
    let period_s = setup.torque.period_s;
    let mut conditions = Condition::study(&config.arm);
    if nominal_only {
        conditions.truncate(1);
    }
    let mut recorder = DiagnosticGraph::new(graph, period_ns, stall_timeout)?;
    let protocol = &config.protocol;
    let n = trial_periods(protocol, period_s);
    let mut runs = Vec::new();
    for c in conditions {
        for &f in families {
            progress(&c, f);
            let id = format!("D-{}-{}", c.id, f.label().to_uppercase());
            recorder
                .configure(graph, f, config)
                .with_context(|| id.clone())?;
            let lead = config.gains.family(f).tracking.lead_s;
            let mut trials = Vec::new();
            for (i, plan) in trial_plans(protocol, &c.arm).into_iter().enumerate() {
                let trial_id = format!("{id} trial {i}");
                recorder
                    .prepare(graph, &setup, f, &c, &plan)
                    .with_context(|| trial_id.clone())?;
                let mut arm = c.arm.clone();
                arm.torque_sensor_seed = plan.sensor_seed;
                let commands = TrialCommands::new(&arm, protocol, plan.kind, lead);
                let samples = recorder.run_trial(commands, n, period_s, &trial_id)?;
                trials.push((plan, samples));
            }
            let result = analyse(f, &c, protocol, period_s, trials).with_context(|| id.clone())?;
            runs.push(StudyRun {
                condition: c.clone(),
                result,
            });
        }
    }
    Ok(runs)
}
