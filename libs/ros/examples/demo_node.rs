//! A small node on the glue crate, used by the interop tests (`tests/python`) and to try the
//! glue by hand. Run it inside a loopback-only namespace:
//!
//! ```text
//! scripts/netns_run.sh demo -- target/debug/examples/demo_node --ros-args -r __ns:=/elbow \
//!     -p gain_v_per_nm:=0.2 --params-file params.yaml -r joint_states:=/sim/joint_states
//! ros2 param list /elbow/demo_node                      # from a ROS 2 shell in the same namespace
//! ros2 param set /elbow/demo_node gain_v_per_nm 50.0    # → Setting parameter failed: … outside [0.0, 10.0]
//! ```
//!
//! It publishes `joint_states`, `~/hydraulic_state` (whose `valve_command_v` echoes the last
//! `valve_command` received, clamped to the limits), `/diagnostics`, and logs parameter changes.
//!
//! `~/reset` (`std_srvs/srv/Trigger`) answers `reset #N`.
//!
//! Own arguments (before `--ros-args`): `--publish-clock` publishes `/clock` (simulation time
//! advancing 1 ms per 1 ms); `--run-seconds S` stops after S seconds (default: run until killed);
//! `--print-readme` prints the parameter table and example YAML and exits.

use anyhow::Context;
use limbact_msgs::builtin_interfaces::Time;
use limbact_msgs::limbact_interfaces::{HydraulicState, ValveCommand};
use limbact_msgs::rosgraph_msgs::Clock;
use limbact_msgs::sensor_msgs::JointState;
use limbact_msgs::std_msgs::Header;
use limbact_msgs::std_srvs::{TriggerRequest, TriggerResponse};
use limbact_ros::diagnostics::{Level, Status};
use limbact_ros::qos::TopicQos;
use limbact_ros::services::ServiceDef;
use limbact_ros::spec::{ParamSpec, ParamSpecSet};
use limbact_ros::RosNode;
use std::time::{Duration, Instant};

fn spec() -> ParamSpecSet {
    ParamSpecSet::new()
        .param(
            ParamSpec::double("gain_v_per_nm", 0.05)
                .unit("V/(N·m)")
                .range(0.0, 10.0)
                .live()
                .describe("proportional gain of the demo loop"),
        )
        .param(
            ParamSpec::double("limits.u_min_v", -10.0)
                .unit("V")
                .range(-10.0, 10.0)
                .live()
                .describe("lowest valve command"),
        )
        .param(
            ParamSpec::double("limits.u_max_v", 10.0)
                .unit("V")
                .range(-10.0, 10.0)
                .live()
                .describe("highest valve command"),
        )
        .param(
            ParamSpec::integer("rate_hz", 50)
                .unit("Hz")
                .range(1.0, 1000.0)
                .describe("publishing rate"),
        )
        .param(
            ParamSpec::string("mode", "pi")
                .choices(&["pi", "pid", "idle"])
                .live()
                .describe("control law"),
        )
        .param(
            ParamSpec::double_array("valve.underlap_m", vec![5.0e-6; 4])
                .unit("m")
                .array_len(4)
                .range(0.0, 1.0e-3)
                .describe("valve underlap per edge"),
        )
        .param(ParamSpec::string("frame_id", "elbow_link").describe("frame of published messages"))
        .rule_less_than("limits.u_min_v", "limits.u_max_v")
}

fn main() {
    if let Err(e) = run() {
        eprintln!("demo_node: {e:#}");
        std::process::exit(1);
    }
}

fn run() -> anyhow::Result<()> {
    // own arguments first: --print-readme must not start DDS
    let (ros_args, own) = limbact_ros::args::RosArgs::from_env()?;
    let mut publish_clock = false;
    let mut run_for: Option<Duration> = None;
    let mut it = own.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--publish-clock" => publish_clock = true,
            "--run-seconds" => {
                let s = it.next().context("--run-seconds needs a value")?;
                let s: f64 = s
                    .parse()
                    .ok()
                    .filter(|s: &f64| s.is_finite() && *s >= 0.0)
                    .with_context(|| format!("--run-seconds '{s}' is not a number of seconds"))?;
                run_for = Some(Duration::from_secs_f64(s));
            }
            "--print-readme" => {
                let spec = spec();
                println!("{}", spec.markdown_table());
                println!("{}", spec.example_yaml("/**"));
                println!("{}", limbact_ros::qos::markdown_table());
                return Ok(());
            }
            other => anyhow::bail!("unknown argument '{other}' (known: --publish-clock, --run-seconds S, --print-readme)"),
        }
    }
    let env = limbact_ros::env::DdsEnv::from_env()?;
    let mut node = RosNode::new("demo_node", "/", spec(), ros_args, env)?;
    let joints = node.publisher::<JointState>("joint_states", TopicQos::StatePublisher)?;
    let hydraulic =
        node.publisher::<HydraulicState>("~/hydraulic_state", TopicQos::StatePublisher)?;
    let commands =
        node.subscription::<ValveCommand>("valve_command", TopicQos::ControlSubscription)?;
    let mut commanded_v: Option<f64> = None;
    let clock = if publish_clock {
        Some(node.clock_publisher()?)
    } else {
        None
    };
    let diagnostics = node.diagnostics()?;
    // ~/reset (std_srvs/Trigger), served in both RMW styles like the parameter services
    let resets = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let resets_in_service = resets.clone();
    let reset_name = node.resolve("~/reset")?;
    let _reset_service = node.serve(vec![ServiceDef::new(
        reset_name,
        move |_: &TriggerRequest| {
            let n = resets_in_service.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            TriggerResponse {
                success: true,
                message: format!("reset #{n}"),
            }
        },
    )])?;
    let changes = node.params().subscribe();
    node.install_log_backend()?;
    let logger = node.logger().clone();
    let params = node.params().clone();
    logger.info(&format!(
        "started as {} (domain {}, localhost only: {}), gain_v_per_nm = {}",
        node.fully_qualified_name(),
        node.dds_env().domain_id,
        node.dds_env().localhost_only(),
        params.f64("gain_v_per_nm")?
    ));
    // the ready line the tests wait for
    println!("READY {}", node.fully_qualified_name());

    let period = Duration::from_secs_f64(1.0 / params.i64("rate_hz")? as f64);
    let start = Instant::now();
    let mut step: u64 = 0;
    let mut overruns = 0u32;
    let mut next = Instant::now();
    loop {
        if run_for.is_some_and(|d| start.elapsed() >= d) {
            break;
        }
        while let Ok(change) = changes.try_recv() {
            for name in &change.changed {
                let v = change
                    .values
                    .get(name)
                    .map(|v| v.to_string())
                    .unwrap_or_default();
                logger.info(&format!("parameter {name} = {v}"));
            }
        }
        if let Some(c) = &clock {
            let sim = Time::from_nanos(start.elapsed().as_nanos() as i64);
            c.publish(Clock { clock: sim })
                .map_err(|e| anyhow::anyhow!("/clock: {e:?}"))?;
        }
        let values = params.values();
        let header = Header {
            stamp: node.now(),
            frame_id: values.str("frame_id")?,
        };
        let angle_rad = (step as f64 * period.as_secs_f64()).sin() * 0.5;
        joints
            .publish(JointState {
                header: header.clone(),
                name: vec!["elbow".into()],
                position: vec![angle_rad],
                velocity: vec![0.0],
                effort: vec![0.0],
            })
            .map_err(|e| anyhow::anyhow!("joint_states: {e:?}"))?;
        while let Ok(Some((cmd, _info))) = commands.take() {
            commanded_v = Some(cmd.u_v);
        }
        // an external valve command wins over the demo's own law
        let own_v = values.f64("gain_v_per_nm")? * angle_rad;
        let u_v = commanded_v
            .unwrap_or(own_v)
            .clamp(values.f64("limits.u_min_v")?, values.f64("limits.u_max_v")?);
        hydraulic
            .publish(HydraulicState {
                header,
                supply_pressure_pa: 7.0e6,
                valve_command_v: u_v,
                ..Default::default()
            })
            .map_err(|e| anyhow::anyhow!("hydraulic_state: {e:?}"))?;
        if step.is_multiple_of(10) {
            let level = if overruns == 0 {
                Level::Ok
            } else {
                Level::Warn
            };
            diagnostics.publish([Status::new(level, "loop", format!("{overruns} overruns"))
                .hardware_id("elbow")
                .value("overruns", overruns)
                .value("mode", values.str("mode")?)])?;
        }
        step += 1;
        next += period;
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        } else {
            overruns += 1;
            next = now;
        }
    }
    logger.info("stopping");
    Ok(())
}
