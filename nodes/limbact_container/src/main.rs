//! `limbact_container`: several limbact nodes in one process, each still an ordinary ROS 2 node.
//!
//! ```text
//! limbact_container [--nodes plant_sim,torque_controller,position_controller] --ros-args \
//!     -r __ns:=/elbow --params-file params/plant_sim.yaml --params-file params/torque_controller.yaml \
//!     --params-file params/position_controller.yaml [-p torque_controller:mode:=mb] \
//!     [-r plant_sim:__node:=elbow_sim] [-r position_controller:__ns:=/other]
//! ```
//!
//! `--nodes` (default: all three) chooses the hosted nodes, at most one of each. The `--ros-args`
//! are the process's, as ROS 2 reads them for a process with several nodes: a rule with a
//! `NODE:` prefix (the node's default name) applies to that node only, one without to all; each
//! node takes its own section of the parameter files. Each hosted node has its own DDS participant,
//! name, namespace, parameters and parameter services, lifecycle, `~/reset`, `/rosout` and
//! `/diagnostics`, exactly as when it runs alone. Between hosted nodes the loop topics go
//! in-process (`limbact_node::runner::local`): the message value is handed over, never serialized,
//! and the subscriber takes no DDS copy of it; every topic is still published on DDS with the QoS
//! of its table row for observers and recorders. All hosted loops run on one thread, so a lockstep
//! period passes from the plant through the controllers and back without a thread switch or a DDS
//! hop (decision 0017).

use limbact_cores::controller::{PositionLaw, TorqueLaw};
use limbact_node::runner::{self, LocalBus, RunnerError, Shell};
use limbact_ros::args::RosArgs;
use limbact_ros::env::DdsEnv;
use limbact_ros::NodeError;
use std::process::ExitCode;

const NAME: &str = "limbact_container";
/// The node kinds this container can host, in start order.
const KINDS: [&str; 3] = ["plant_sim", "torque_controller", "position_controller"];

/// The hosted node kinds from the program's own arguments (`--nodes a,b`).
fn hosted(own: &[String]) -> Result<Vec<&'static str>, RunnerError> {
    let mut chosen: Option<Vec<&'static str>> = None;
    let mut it = own.iter();
    while let Some(arg) = it.next() {
        let list = match arg.strip_prefix("--nodes=") {
            Some(v) => v.to_string(),
            None if arg == "--nodes" => it.next().cloned().ok_or(RunnerError::Setup {
                what: "--nodes",
                reason: "needs a comma-separated list of nodes".into(),
            })?,
            None => {
                return Err(RunnerError::UnknownArgument {
                    node: NAME,
                    arg: arg.clone(),
                })
            }
        };
        let mut kinds = Vec::new();
        for name in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let kind = KINDS
                .iter()
                .find(|k| **k == name)
                .ok_or_else(|| RunnerError::Setup {
                    what: "--nodes",
                    reason: format!("unknown node '{name}' (known: {})", KINDS.join(", ")),
                })?;
            if kinds.contains(kind) {
                return Err(RunnerError::Setup {
                    what: "--nodes",
                    reason: format!("'{name}' twice (one of each node per container)"),
                });
            }
            kinds.push(*kind);
        }
        chosen = Some(kinds);
    }
    let mut kinds = chosen.unwrap_or_else(|| KINDS.to_vec());
    if kinds.is_empty() {
        return Err(RunnerError::Setup {
            what: "--nodes",
            reason: "no node to host".into(),
        });
    }
    kinds.sort_by_key(|k| KINDS.iter().position(|x| x == k));
    Ok(kinds)
}

fn run() -> Result<(), RunnerError> {
    let (args, own) = RosArgs::from_env().map_err(NodeError::from)?;
    let kinds = hosted(&own)?;
    let env = DdsEnv::from_env().map_err(NodeError::Env)?;
    let bus = LocalBus::shared();
    // every node's publishers first, so each subscription knows what is in-process
    let mut connects = Vec::new();
    for kind in kinds {
        let (a, e) = (args.clone(), env.clone());
        connects.push(match kind {
            "plant_sim" => {
                runner::prepare_plant(Shell::hosted(kind, plant_sim::spec(), a, e)?, &bus)?
            }
            "torque_controller" => runner::prepare_controller::<TorqueLaw>(
                Shell::hosted(kind, torque_controller::spec(), a, e)?,
                &bus,
            )?,
            _ => runner::prepare_controller::<PositionLaw>(
                Shell::hosted(kind, position_controller::spec(), a, e)?,
                &bus,
            )?,
        });
    }
    let loops = connects
        .into_iter()
        .map(|connect| connect(&bus))
        .collect::<Result<Vec<_>, _>>()?;
    runner::run_hosted(loops)
}

fn main() -> ExitCode {
    runner::exit_code(NAME, run())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn own(args: &[&str]) -> Vec<String> {
        args.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn all_three_nodes_by_default_and_a_chosen_set_in_start_order() {
        assert_eq!(hosted(&[]).unwrap(), KINDS.to_vec());
        assert_eq!(
            hosted(&own(&["--nodes", "torque_controller,plant_sim"])).unwrap(),
            vec!["plant_sim", "torque_controller"]
        );
        assert_eq!(
            hosted(&own(&["--nodes=position_controller"])).unwrap(),
            vec!["position_controller"]
        );
    }

    #[test]
    fn unknown_twice_empty_or_stray_arguments_are_refused_with_the_reason() {
        let e = hosted(&own(&["--nodes", "plant_sim,scenario"])).unwrap_err();
        assert!(e.to_string().contains("unknown node 'scenario'"), "{e}");
        let e = hosted(&own(&["--nodes", "plant_sim,plant_sim"])).unwrap_err();
        assert!(e.to_string().contains("twice"), "{e}");
        let e = hosted(&own(&["--nodes", ""])).unwrap_err();
        assert!(e.to_string().contains("no node"), "{e}");
        let e = hosted(&own(&["--nodes"])).unwrap_err();
        assert!(e.to_string().contains("comma-separated"), "{e}");
        let e = hosted(&own(&["-p"])).unwrap_err();
        assert!(e.to_string().contains("unknown argument '-p'"), "{e}");
    }
}
