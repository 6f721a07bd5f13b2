//! The node around the driver's core: the ROS contract of `plant_sim` (state topics out,
//! `valve_command` and the latched `estop` in, `~/reset`, the lifecycle services, `/diagnostics`)
//! and the lifecycle of the bus (configure = scan and map, activate = arm, a fault = safe state).

use crate::bus::{self, BusError, ScanPolicy};
use crate::core::DriverCore;
use crate::cycle::{now_ns, spawn_cycle, CycleSample, CycleStats, Shared};
use crate::error::OrMsg;
use crate::outputs::{Outputs, TorqueModel};
use crate::status::{actuator_status, LoopView};
use anyhow::{anyhow, Context as _};
use limbact_hydraulics::Mechanics;
use limbact_msgs::lifecycle_msgs::{Transition as T, TransitionEvent};
use limbact_msgs::limbact_interfaces::ValveCommand;
use limbact_msgs::std_msgs::Bool;
use limbact_node::convert::JointNames;
use limbact_node::lifecycle;
use limbact_node::stamps::ns_from_time;
use limbact_node::topics;
use limbact_node::TimeMode;
use limbact_param_doc::ParamChoice;
use limbact_ros::qos::TopicQos;
use limbact_ros::RosNode;
use limbact_safety::GuardParams;
use ros2_client::Publisher;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Why configure or activate was refused.
#[derive(Debug, thiserror::Error)]
enum ArmError {
    #[error(transparent)]
    Bus(#[from] BusError),
    #[error("{0}")]
    Guard(String),
}

/// The node: reads the command line, configures and arms the bus (with `autostart`), runs the
/// cycle thread and the node loop until SIGINT/SIGTERM.
pub fn run() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let bus = crate::spec::bus_from_args(&args)?;
    let bus_values = bus.as_ref().map(|b| b.1.clone()).unwrap_or_default();
    let (mut node, own) =
        RosNode::from_command_line("joint_driver", "/", crate::spec::spec(&bus_values)?)
            .or_msg()?;
    if let Some(a) = own.first() {
        return Err(anyhow!(
            "unknown argument '{a}' (joint_driver takes only ROS arguments after --ros-args)"
        ));
    }
    let (layout, _) = bus.context("no bus layout")?;
    let params = node.params().clone();
    let interface = params.str("interface").or_msg()?;
    let period = Duration::from_secs_f64(params.f64("period_s").or_msg()?);
    let deadline = Duration::from_secs_f64(params.f64("frame_deadline_s").or_msg()?);
    let configure_timeout = Duration::from_secs_f64(params.f64("configure_timeout_s").or_msg()?);
    let scan_policy = ScanPolicy {
        frame_timeout: Duration::from_secs_f64(params.f64("frame_timeout_s").or_msg()?),
        frame_resends: usize::try_from(params.i64("frame_resends").or_msg()?)
            .context("frame_resends")?,
        attempts: u32::try_from(params.i64("scan_attempts").or_msg()?).context("scan_attempts")?,
        budget: configure_timeout,
    };
    let release_budget = configure_timeout / 4;
    let names = JointNames::with_prefix(&params.str("joint_prefix").or_msg()?);
    let torques = TorqueModel {
        displacement_m3_per_rad: params.f64("actuator.displacement_m3_per_rad").or_msg()?,
        stiffness_nm_per_rad: params.f64("spring.stiffness_nm_per_rad").or_msg()?,
        rigid: Mechanics::from_serde_name(&params.str("mechanics").or_msg()?)? == Mechanics::Rigid,
    };
    let autostart = params.bool("autostart").or_msg()?;
    let _description =
        limbact_node::description::publish_for_driver(&mut node, torques.displacement_m3_per_rad)?;
    let core = DriverCore::new(
        &layout,
        params
            .values()
            .deserialize_group::<GuardParams>("safety")
            .or_msg()?,
        params.f64("velocity_filter_hz").or_msg()?,
        torques.displacement_m3_per_rad,
    )?;
    // SIGINT/SIGTERM: the runner's one shutdown path (decision 0019)
    let stop = limbact_node::shutdown::install().context("SIGINT/SIGTERM handling")?;

    let outputs = Outputs::advertise(&mut node)?;
    let commands = node
        .subscription::<ValveCommand>(
            topics::VALVE_COMMAND,
            TimeMode::Realtime.control_input_qos(),
        )
        .or_msg()?;
    let estop = node
        .subscription::<Bool>(topics::ESTOP, TopicQos::Latched)
        .or_msg()?;
    // a reset after a bus fault leaves OP and scans again: answered within both budgets
    let (_reset_server, resets) = limbact_node::reset::serve_reset_answering_within(
        &mut node,
        configure_timeout + release_budget + Duration::from_secs(2),
    )
    .or_msg()?;
    let (_lifecycle_server, life_state, lifecycle_requests) =
        lifecycle::serve(&mut node).or_msg()?;
    let events: Publisher<TransitionEvent> = node
        .publisher("~/transition_event", TopicQos::Events)
        .or_msg()?;
    let changes = params.subscribe();
    let diagnostics = node.diagnostics().or_msg()?;
    let logger = node.logger().clone();

    let shared = Arc::new(Mutex::new(Shared {
        core,
        bus: None,
        state: lifecycle::UNCONFIGURED,
        stats: CycleStats::default(),
        last_bus_error: String::new(),
        fault_cycle: None,
    }));
    let take = |label: &str, id: u8, to: u8| {
        let from = life_state.get();
        life_state.set(to);
        let _ = events.publish(lifecycle::event(now_ns(), id, label, from, to));
        logger.info(&format!(
            "lifecycle: {label}: {} → {}",
            lifecycle::state_label(from),
            lifecycle::state_label(to)
        ));
    };
    // configure: open, scan, compare identities, map, OP with outputs 0 (the guard is not armed yet)
    let configure = |sh: &mut Shared| -> Result<(), ArmError> {
        if sh.bus.is_none() {
            let t0 = Instant::now();
            let b = bus::configure(&interface, &layout, &scan_policy)?;
            logger.info(&format!(
                "{interface}: {} SubDevices match the parameters, OP in {:.0} ms ({} scan{})",
                layout.slots.len(),
                t0.elapsed().as_secs_f64() * 1e3,
                b.attempts,
                if b.attempts == 1 {
                    ""
                } else {
                    "s: the earlier ones hit a lost frame or a late state change"
                }
            ));
            sh.bus = Some(b);
        }
        Ok(())
    };
    // leave OP: 0 V and enable off first
    let release = |sh: &mut Shared| {
        sh.core.guard.deactivate();
        if let Some(b) = sh.bus.take() {
            if let Err(e) = b.shutdown(deadline, release_budget) {
                logger.warn(&format!("leaving OP: {e}"));
            }
        }
    };
    let arm = |sh: &mut Shared| -> Result<(), ArmError> {
        if life_state.get() == lifecycle::UNCONFIGURED {
            configure(sh)?;
            take("configure", T::TRANSITION_CONFIGURE, lifecycle::INACTIVE);
        }
        if life_state.get() == lifecycle::INACTIVE {
            configure(sh)?;
            sh.core
                .guard
                .activate(now_ns())
                .map_err(|e| ArmError::Guard(e.to_string()))?;
            take("activate", T::TRANSITION_ACTIVATE, lifecycle::ACTIVE);
        }
        Ok(())
    };
    if autostart {
        let mut sh = shared.lock().map_err(|_| anyhow!("poisoned"))?;
        if let Err(err) = arm(&mut sh) {
            logger.error(&format!("configure refused: {err}"));
            eprintln!("joint_driver: configure refused: {err}");
            return Err(anyhow!("configure refused: {err}"));
        }
    }
    let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel();
    spawn_cycle(shared.clone(), period, deadline, tx, stop.clone())?;
    // after the cycle and EtherCAT TX/RX threads exist: every thread of the process at SCHED_FIFO
    let scheduling = limbact_node::realtime::schedule_node(
        TimeMode::Realtime,
        params.i64("thread_priority").or_msg()?,
        |m| logger.warn(m),
    );
    logger.info(&format!(
        "{} running on {interface}, period {:.3} ms",
        node.fully_qualified_name(),
        period.as_secs_f64() * 1e3
    ));

    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_time()
        .build()
        .context("tokio runtime")?;
    runtime.block_on(async {
        let mut last_diag = Instant::now();
        let mut undecodable = 0u64;
        let mut last_error = String::new();
        let mut last_sample: Option<CycleSample> = None;
        loop {
            tokio::select! {
                // the stop first: the cycle thread ends on the same request, and its closed channel
                // must not be read as a failure
                biased;
                signal = stop.requested() => {
                    logger.info(&format!("shutting down on {signal}: 0 V and enable off, then leaving OP"));
                    // the cycle thread sees the same request: its last frames carry 0 V and enable
                    // off, then it leaves OP and ends (its channel closes)
                    let _ = tokio::time::timeout(release_budget + Duration::from_secs(1), async {
                        while rx.recv().await.is_some() {}
                    })
                    .await;
                    if let Some((id, label, goal)) = lifecycle::shutdown_from(life_state.get()) {
                        take(label, id, goal);
                    }
                    tokio::time::sleep(limbact_node::shutdown::LINGER).await;
                    return Ok(());
                },
                taken = commands.async_take() => match taken {
                    Ok((cmd, _)) => match ns_from_time(&cmd.header.stamp) {
                        Some(s) => {
                            let mut sh = shared.lock().map_err(|_| anyhow!("poisoned"))?;
                            if let Err(reason) = sh.core.guard.offer(now_ns(), s, cmd.u_v) {
                                last_error = format!("valve_command {} V dropped: {reason:?}", cmd.u_v);
                            }
                            // the controller's last command before a controlled stop (decision 0010)
                            if cmd.header.frame_id == topics::CONTROLLED_STOP_FRAME_ID && sh.core.guard.end_of_commands(s) {
                                logger.info("the valve's controller stopped cleanly (its last command said so): 0 V until the next controller's commands, nothing latched");
                            }
                        }
                        None => { undecodable += 1; last_error = format!("valve_command with an invalid stamp {:?}", cmd.header.stamp); }
                    },
                    Err(err) => { undecodable += 1; last_error = format!("valve_command: {err:?}"); }
                },
                msg = estop.async_take() => if let Ok((b, _)) = msg {
                    let mut sh = shared.lock().map_err(|_| anyhow!("poisoned"))?;
                    sh.core.guard.set_estop(b.data);
                    if b.data { logger.error("e-stop pressed: safe state latched"); }
                },
                s = rx.recv() => {
                    let Some(s) = s else {
                        if stop.now().is_some() {
                            continue; // the stop arm takes it from here
                        }
                        return Err(anyhow!("the cycle thread ended"));
                    };
                    let t = ns_from_time(&s.stamp).unwrap_or(0) as f64 * 1e-9;
                    outputs.publish(&torques.signals(&s.reading, s.u_v, t), &names, s.stamp);
                    last_sample = Some(s);
                    // the guard or a bus fault disarmed an active node: say so
                    let sh = shared.lock().map_err(|_| anyhow!("poisoned"))?;
                    if life_state.get() == lifecycle::ACTIVE && (!sh.core.guard.is_active() || sh.core.bus_fault.is_some()) {
                        let why = sh.core.bus_fault.as_ref().map(|f| f.to_string()).or_else(|| sh.core.guard.latched().map(|f| f.to_string())).unwrap_or_else(|| "disarmed".into());
                        drop(sh);
                        logger.error(&format!("safe state: {why}"));
                        take("deactivate", T::TRANSITION_DEACTIVATE, lifecycle::INACTIVE);
                    }
                },
            }
            while let Ok(change) = changes.try_recv() {
                if let Ok(g) = change.values.deserialize_group::<GuardParams>("safety") {
                    if let Ok(mut sh) = shared.lock() { sh.core.guard.set_params(g); }
                }
            }
            while let Ok(request) = lifecycle_requests.try_recv() {
                let mut sh = shared.lock().map_err(|_| anyhow!("poisoned"))?;
                let ok = match request.goal {
                    lifecycle::INACTIVE if life_state.get() == lifecycle::UNCONFIGURED => configure(&mut sh).map_err(|e| logger.error(&format!("configure refused: {e}"))).is_ok(),
                    lifecycle::ACTIVE => configure(&mut sh).and_then(|()| sh.core.guard.activate(now_ns()).map_err(|e| ArmError::Guard(e.to_string()))).map_err(|e| logger.warn(&format!("activate refused: {e}"))).is_ok(),
                    lifecycle::INACTIVE => { sh.core.guard.deactivate(); true }
                    _ => { release(&mut sh); true }
                };
                sh.state = request.goal;
                drop(sh);
                if ok { take(request.label, request.transition_id, request.goal); }
                request.done(ok);
            }
            // `~/reset`: the requests queued now get one reset and its answer; those that come in
            // while it runs (a client asking again) get the same answer
            let mut waiting: Vec<_> = std::iter::from_fn(|| resets.try_recv().ok()).collect();
            if !waiting.is_empty() {
                let t0 = Instant::now();
                let mut sh = shared.lock().map_err(|_| anyhow!("poisoned"))?;
                let reset = sh.core.guard.reset();
                if sh.core.bus_fault.is_some() {
                    // after a bus fault: leave OP, scan again, compare identities again
                    release(&mut sh);
                    sh.core.reset_bus();
                }
                if life_state.get() == lifecycle::ACTIVE {
                    take("deactivate", T::TRANSITION_DEACTIVATE, lifecycle::INACTIVE);
                }
                let armed = reset.map_err(|e| ArmError::Guard(e.to_string())).and_then(|()| if autostart { arm(&mut sh) } else { configure(&mut sh) });
                drop(sh);
                let (ok, message) = match armed {
                    Ok(()) => (true, format!("reset: {}", lifecycle::state_label(life_state.get()))),
                    Err(reason) => {
                        logger.error(&format!("reset refused after {:.0} ms: {reason}", t0.elapsed().as_secs_f64() * 1e3));
                        (false, format!("reset refused: {reason}"))
                    }
                };
                waiting.extend(std::iter::from_fn(|| resets.try_recv().ok()));
                for request in waiting {
                    request.done(ok, message.clone());
                }
            }
            if last_diag.elapsed() >= Duration::from_secs(1) {
                last_diag = Instant::now();
                let mut sh = shared.lock().map_err(|_| anyhow!("poisoned"))?;
                let status = actuator_status(
                    &mut sh,
                    &LoopView {
                        lifecycle_state: life_state.get(),
                        interface: &interface,
                        undecodable,
                        last_error: &last_error,
                        valve_command_v: last_sample.as_ref().map_or(f64::NAN, |s| s.u_v),
                        scheduling: &scheduling.describe(),
                    },
                );
                drop(sh);
                if let Err(e) = diagnostics.publish([status]) {
                    logger.warn(&format!("cannot publish /diagnostics: {e}"));
                }
            }
        }
    })
}
