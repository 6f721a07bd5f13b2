//! `limbact_container`: several limbact nodes in one process, each still an ordinary ROS 2 node.
//!
//! ```text
//! limbact_container [--nodes plant_sim,torque_controller,position_controller] --ros-args \
//!     -r __ns:=/elbow --params-file params/plant_sim.yaml --params-file params/torque_controller.yaml \
//!     --params-file params/position_controller.yaml [-p torque_controller:mode:=mb] \
//!     [-r plant_sim:__node:=elbow_sim] [-r position_controller:__ns:=/other]
//! limbact_container --nodes plant_sim,torque_controller,position_controller,scenario \
//!     --out results --quick --ros-args -r __ns:=/elbow -p time_mode:=lockstep --params-file …
//! ```
//!
//! `--nodes` (default: plant_sim, torque_controller and position_controller) chooses the hosted
//! nodes among those and `diagnostic_controller` and `scenario`, at most one of each. With
//! `scenario` hosted, the other arguments before `--ros-args` are the scenario's own (`scenario
//! --help`), the container ends `--linger-s` (default 1 s: reliable subscribers outside the process
//! may still be taking the last samples) after the scenario is done and exits with its result. The
//! scenario runs on the hosted loops' thread and each of its waits runs the loops
//! (`scenario::Waits`), so a lockstep period passes through every node without a thread switch; it
//! takes the hosted nodes' topics in-process too. The `--ros-args` are the process's, as ROS 2
//! reads them for a process with several nodes: a rule with a `NODE:` prefix (the node's default
//! name) applies to that node only, one without to all; each node takes its own section of the
//! parameter files. Each hosted node has its own DDS participant, name, namespace, parameters and
//! parameter services, lifecycle, `~/reset`, `/rosout` and `/diagnostics`, exactly as when it runs
//! alone. Between hosted nodes the loop topics go in-process (`limbact_node::runner::local`): the
//! message value is handed over, never serialized, and the subscriber takes no DDS copy of it;
//! every topic is still published on DDS with the QoS of its table row for observers and recorders
//! (a loop topic with no DDS reader anywhere is not written: `limbact_ros::ReaderWatch`). All
//! hosted loops run on one thread, so a lockstep period passes from the plant through the
//! controllers and back without a thread switch or a DDS hop (decision 0017).

use limbact_cores::controller::{PositionLaw, TorqueLaw};
use limbact_cores::diagnostic::DiagnosticLaw;
use limbact_node::runner::{self, LocalBus, RunnerError, Shell};
use limbact_ros::args::RosArgs;
use limbact_ros::env::DdsEnv;
use limbact_ros::{NodeError, RosNode};
use std::process::ExitCode;
use std::rc::Rc;
use std::time::Duration;

const NAME: &str = "limbact_container";
/// The node kinds this container can host, in start order.
const KINDS: [&str; 5] = [
    "plant_sim",
    "torque_controller",
    "position_controller",
    "diagnostic_controller",
    SCENARIO,
];
/// The hosted nodes when `--nodes` is not given.
const DEFAULT_KINDS: [&str; 3] = ["plant_sim", "torque_controller", "position_controller"];
const SCENARIO: &str = "scenario";

/// How long the hosted nodes stay after the scenario is done, by default: reliable subscribers
/// outside the process (a recorder) may still be taking the last samples, and they are gone with
/// the process.
const DEFAULT_LINGER: Duration = Duration::from_secs(1);

/// What the program's own arguments say.
#[derive(Debug, PartialEq)]
struct Hosting {
    /// the hosted node kinds (`--nodes a,b`), in start order
    kinds: Vec<&'static str>,
    /// the scenario's arguments: every one that is not the container's (refused when the scenario
    /// is not hosted)
    scenario_args: Vec<String>,
    /// `--linger-s`: how long the nodes stay after the scenario is done
    linger: Duration,
}

fn linger_of(text: &str) -> Result<Duration, RunnerError> {
    text.trim()
        .parse::<f64>()
        .ok()
        .filter(|s| s.is_finite() && (0.0..=3600.0).contains(s))
        .map(Duration::from_secs_f64)
        .ok_or_else(|| RunnerError::Setup {
            what: "--linger-s",
            reason: format!("'{text}' is not a number of seconds from 0 to 3600"),
        })
}

fn hosted(own: &[String]) -> Result<Hosting, RunnerError> {
    let mut chosen: Option<Vec<&'static str>> = None;
    let mut rest = Vec::new();
    let mut linger = None;
    let mut it = own.iter();
    while let Some(arg) = it.next() {
        if let Some(v) = arg.strip_prefix("--linger-s=") {
            linger = Some(linger_of(v)?);
            continue;
        }
        if arg == "--linger-s" {
            let v = it.next().ok_or(RunnerError::Setup {
                what: "--linger-s",
                reason: "needs a number of seconds".into(),
            })?;
            linger = Some(linger_of(v)?);
            continue;
        }
        let list = match arg.strip_prefix("--nodes=") {
            Some(v) => v.to_string(),
            None if arg == "--nodes" => it.next().cloned().ok_or(RunnerError::Setup {
                what: "--nodes",
                reason: "needs a comma-separated list of nodes".into(),
            })?,
            None => {
                rest.push(arg.clone());
                continue;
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
    let mut kinds = chosen.unwrap_or_else(|| DEFAULT_KINDS.to_vec());
    if kinds.is_empty() {
        return Err(RunnerError::Setup {
            what: "--nodes",
            reason: "no node to host".into(),
        });
    }
    kinds.sort_by_key(|k| KINDS.iter().position(|x| x == k));
    let scenario = kinds.contains(&SCENARIO);
    if let Some(arg) = rest.first() {
        if !scenario {
            return Err(RunnerError::UnknownArgument {
                node: NAME,
                arg: arg.clone(),
            });
        }
    }
    if linger.is_some() && !scenario {
        return Err(RunnerError::Setup {
            what: "--linger-s",
            reason: "only with the scenario hosted (without it the container runs until stopped)"
                .into(),
        });
    }
    Ok(Hosting {
        kinds,
        scenario_args: rest,
        linger: linger.unwrap_or(DEFAULT_LINGER),
    })
}

fn scenario_failed(e: anyhow::Error) -> RunnerError {
    RunnerError::Hosted {
        node: SCENARIO,
        reason: format!("{e:#}"),
    }
}

/// The hosted scenario with its publishers; `None` when it only printed its help.
fn prepare_scenario(
    own: Vec<String>,
    args: RosArgs,
    env: DdsEnv,
    bus: &LocalBus,
) -> Result<Option<scenario::Started>, RunnerError> {
    let Some(plan) = scenario::plan(own).map_err(scenario_failed)? else {
        return Ok(None);
    };
    let node = RosNode::new(SCENARIO, "/", scenario::param_spec(), args, env)?;
    Ok(Some(plan.start(node, bus).map_err(scenario_failed)?))
}

fn run() -> Result<(), RunnerError> {
    let (args, own) = RosArgs::from_env().map_err(NodeError::from)?;
    let Hosting {
        kinds,
        scenario_args,
        linger,
    } = hosted(&own)?;
    let env = DdsEnv::from_env().map_err(NodeError::Env)?;
    // one DDS participant for every hosted node (issue 25, decision 0026)
    limbact_ros::participant::share_in_process();
    let bus = LocalBus::shared();
    // every node's publishers first, so each subscription knows what is in-process
    let mut connects = Vec::new();
    let mut scenario = None;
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
            "position_controller" => runner::prepare_controller_with::<PositionLaw>(
                Shell::hosted(kind, position_controller::spec(), a, e)?,
                &bus,
                Some(position_controller::companion()),
            )?,
            "diagnostic_controller" => runner::prepare_controller::<DiagnosticLaw>(
                Shell::hosted(kind, diagnostic_controller::spec(), a, e)?,
                &bus,
            )?,
            _ => {
                match prepare_scenario(scenario_args.clone(), a, e, &bus)? {
                    Some(started) => scenario = Some(started),
                    None => return Ok(()),
                }
                continue;
            }
        });
    }
    let loops = connects
        .into_iter()
        .map(|connect| connect(&bus))
        .collect::<Result<Vec<_>, _>>()?;
    let Some(started) = scenario else {
        return runner::run_hosted(loops);
    };
    // the scenario on the loops' thread: its waits run them
    let connected = started.connect(&bus).map_err(scenario_failed)?;
    let loops = Rc::new(runner::HostedLoops::start(NAME, loops)?);
    connected
        .run(scenario::Waits::driving(loops.clone()))
        .map_err(scenario_failed)?;
    loops.run_for(linger);
    Ok(())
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
        assert_eq!(hosted(&[]).unwrap().kinds, DEFAULT_KINDS.to_vec());
        assert_eq!(
            hosted(&own(&["--nodes", "torque_controller,plant_sim"]))
                .unwrap()
                .kinds,
            vec!["plant_sim", "torque_controller"]
        );
        assert_eq!(
            hosted(&own(&["--nodes=position_controller"]))
                .unwrap()
                .kinds,
            vec!["position_controller"]
        );
    }

    #[test]
    fn with_the_scenario_hosted_the_other_arguments_are_the_scenarios() {
        let h = hosted(&own(&[
            "--out",
            "/tmp/r",
            "--nodes",
            "scenario,plant_sim,diagnostic_controller",
            "--quick",
        ]))
        .unwrap();
        assert_eq!(
            h.kinds,
            vec!["plant_sim", "diagnostic_controller", "scenario"]
        );
        assert_eq!(h.scenario_args, own(&["--out", "/tmp/r", "--quick"]));
        assert_eq!(h.linger, DEFAULT_LINGER);
        let h = hosted(&own(&["--nodes", "scenario", "--linger-s", "0.25"])).unwrap();
        assert_eq!(h.linger, Duration::from_millis(250));
        assert!(h.scenario_args.is_empty());
    }

    #[test]
    fn unknown_twice_empty_or_stray_arguments_are_refused_with_the_reason() {
        let e = hosted(&own(&["--nodes", "plant_sim,joint_driver"])).unwrap_err();
        assert!(e.to_string().contains("unknown node 'joint_driver'"), "{e}");
        let e = hosted(&own(&["--nodes", "plant_sim,plant_sim"])).unwrap_err();
        assert!(e.to_string().contains("twice"), "{e}");
        let e = hosted(&own(&["--nodes", ""])).unwrap_err();
        assert!(e.to_string().contains("no node"), "{e}");
        let e = hosted(&own(&["--nodes"])).unwrap_err();
        assert!(e.to_string().contains("comma-separated"), "{e}");
        let e = hosted(&own(&["-p"])).unwrap_err();
        assert!(e.to_string().contains("unknown argument '-p'"), "{e}");
        let e = hosted(&own(&["--nodes", "plant_sim", "--quick"])).unwrap_err();
        assert!(e.to_string().contains("unknown argument '--quick'"), "{e}");
        let e = hosted(&own(&["--nodes", "scenario", "--linger-s", "-1"])).unwrap_err();
        assert!(
            e.to_string().contains("'-1' is not a number of seconds"),
            "{e}"
        );
        let e = hosted(&own(&["--linger-s=2"])).unwrap_err();
        assert!(
            e.to_string().contains("only with the scenario hosted"),
            "{e}"
        );
    }
}
