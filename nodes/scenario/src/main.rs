//! `scenario`: runs the paper's experiment matrix on the node graph.
//!
//! ```text
//! scenario --out DIR [--quick] [--only T-MB-50,P-MB-50] [--params FILE]... --ros-args -r __ns:=/elbow [-p time_mode:=realtime]
//! ```
//!
//! For each experiment of the matrix (`limbact_experiments::MatrixConfig`, reduced by the options)
//! it derives the plant and controller settings from `Setup::for_experiment`, sets them through the
//! nodes' parameter services, resets the controllers and the plant, publishes the reference of each
//! controller period stamped with that period (lockstep: when it sees the plant's `joint_states` of
//! the period, again when the plant re-publishes it; with `--send-ahead` period k+1's as soon as it
//! sees period k's), records every topic and checks that no sample was lost. What it does when is
//! `limbact_scenario::ScenarioCore`; this program is its DDS shell. It writes per run a rosbag2 folder (MCAP) and a CSV, then `summary.json`,
//! figures, `report.md` and `index.html` (see the README's "Results folder").
//!
//! On `/diagnostics` it publishes, about once a second and at every change, the status
//! `scenario: experiment <id>` of the experiment running (index in the matrix, periods done, samples
//! recorded and lost, result and metrics when it is done) and `scenario: matrix` (experiments done
//! of the whole matrix).
//!
//! `scenario --print-params[=yaml]` prints its ROS parameters (docs/parameters.md) without DDS.

use limbact_node::runner::LocalBus;
use limbact_ros::args::RosArgs;
use limbact_ros::RosNode;
use scenario::{param_spec, plan, Waits};
use std::process::ExitCode;

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("scenario: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run() -> anyhow::Result<()> {
    let (ros_args, own) = RosArgs::from_env()?;
    if RosNode::print_params_if_asked("scenario", &param_spec(), &ros_args, &own)? {
        return Ok(());
    }
    let Some(plan) = plan(own)? else {
        return Ok(());
    };
    let (node, _) = RosNode::from_command_line("scenario", "/", param_spec())?;
    let bus = LocalBus::none();
    plan.start(node, &bus)?
        .connect(&bus)?
        .run(Waits::sleeping())
}
