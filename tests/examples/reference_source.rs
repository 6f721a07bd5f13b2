//! An external reference source in a process of its own, publishing the way an rclpy application
//! (or `ros2 topic pub -r 100`) does: a wall-clock timer, `header.stamp` = now, a reliable
//! keep-last-10 publisher. Gaps can be injected to test the controllers' controlled hold
//! (docs/decisions/0010-stop-categories.md).
//!
//! ```text
//! reference_source --ns /t --kind position --value 0.0 --rate-hz 100 --duration-s 8 \
//!     --gap 2.0:0.05 --gap 4.0:0.15 --gap 6.0:1.0
//! ```
//!
//! Prints `ready` once the publisher exists, then at the end `sent N` and `gaps G`. Inherits the
//! caller's network namespace (DDS only inside loopback-only namespaces).

use clap::Parser;
use limbact_msgs::limbact_interfaces::{PositionReference, TorqueReference};
use limbact_msgs::std_msgs::Header;
use limbact_node::{topics, TimeMode};
use limbact_ros::args::RosArgs;
use limbact_ros::env::{DdsEnv, DiscoveryRange};
use limbact_ros::spec::ParamSpecSet;
use limbact_ros::RosNode;
use std::time::{Duration, Instant};

#[derive(Parser, Debug)]
#[command(about = "A 100 Hz reference publisher like an rclpy application, with injected gaps")]
struct Cli {
    /// namespace of the joint
    #[arg(long, default_value = "/elbow")]
    ns: String,
    /// position (rad, to position_reference) or torque (N·m, to torque_reference)
    #[arg(long, default_value = "position")]
    kind: String,
    /// the reference value (rad or N·m)
    #[arg(long, default_value_t = 0.0)]
    value: f64,
    #[arg(long, default_value_t = 100.0)]
    rate_hz: f64,
    /// stop after this long (s); 0 = until killed
    #[arg(long, default_value_t = 0.0)]
    duration_s: f64,
    /// `START_S:LENGTH_S`: publish nothing from START_S for LENGTH_S (repeatable)
    #[arg(long = "gap", value_parser = parse_gap)]
    gaps: Vec<(f64, f64)>,
}

fn parse_gap(s: &str) -> Result<(f64, f64), String> {
    let (a, b) = s
        .split_once(':')
        .ok_or_else(|| format!("gap '{s}' is not START_S:LENGTH_S"))?;
    let start: f64 = a.parse().map_err(|e| format!("gap start '{a}': {e}"))?;
    let length: f64 = b.parse().map_err(|e| format!("gap length '{b}': {e}"))?;
    if !(start >= 0.0 && length > 0.0) {
        return Err(format!("gap '{s}': start must be >= 0 and length > 0"));
    }
    Ok((start, length))
}

fn main() -> Result<(), String> {
    let cli = Cli::parse();
    if !(cli.rate_hz > 0.0 && cli.rate_hz <= 10_000.0) {
        return Err(format!(
            "--rate-hz must be in (0, 10000], got {}",
            cli.rate_hz
        ));
    }
    let (args, _) = RosArgs::parse(["--ros-args", "-r", &format!("__ns:={}", cli.ns)])
        .map_err(|e| e.to_string())?;
    let env = DdsEnv {
        domain_id: 0,
        discovery_range: DiscoveryRange::Localhost,
    };
    let mut node = RosNode::new("reference_source", "/", ParamSpecSet::new(), args, env)
        .map_err(|e| e.to_string())?;
    // rclpy's default publisher: reliable, volatile, keep last 10
    let qos = TimeMode::Lockstep.stream_publisher_qos();
    let position = node
        .publisher::<PositionReference>(topics::POSITION_REFERENCE, qos)
        .map_err(|e| e.to_string())?;
    let torque = node
        .publisher::<TorqueReference>(topics::TORQUE_REFERENCE, qos)
        .map_err(|e| e.to_string())?;
    let is_position = match cli.kind.as_str() {
        "position" => true,
        "torque" => false,
        k => return Err(format!("--kind must be position or torque, got '{k}'")),
    };
    println!("ready");
    let period = Duration::from_secs_f64(1.0 / cli.rate_hz);
    let start = Instant::now();
    let mut next = start;
    let (mut sent, mut skipped) = (0u64, 0u64);
    loop {
        let t = start.elapsed().as_secs_f64();
        if cli.duration_s > 0.0 && t >= cli.duration_s {
            break;
        }
        let in_gap = cli.gaps.iter().any(|(a, l)| t >= *a && t < a + l);
        if in_gap {
            skipped += 1;
        } else {
            let header = Header::new(node.now(), "");
            let r = if is_position {
                position
                    .publish(PositionReference {
                        header,
                        position_rad: cli.value,
                        velocity_rad_s: 0.0,
                        acceleration_rad_s2: 0.0,
                    })
                    .map_err(|e| format!("{e:?}"))
            } else {
                torque
                    .publish(TorqueReference {
                        header,
                        torque_nm: cli.value,
                        torque_rate_nm_s: 0.0,
                    })
                    .map_err(|e| format!("{e:?}"))
            };
            if let Err(e) = r {
                eprintln!("reference_source: publish failed: {e}");
            }
            sent += 1;
        }
        // a timer like rclpy's: the next tick from the schedule, late ticks are not bunched
        next += period;
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        } else {
            next = now;
        }
    }
    println!("sent {sent}");
    println!("skipped {skipped}");
    Ok(())
}
