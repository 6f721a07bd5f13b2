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
//!
//! The scenario is a library too, so that `limbact_container` can host it beside the nodes it
//! drives: [`plan`] reads the command line (no DDS), [`Plan::start`] makes the node's publishers,
//! [`Started::connect`] its subscriptions (in-process where the [`LocalBus`] says so) and
//! [`Connected::run`] runs the matrix on the calling thread. In the container that is the hosted
//! nodes' thread, and every wait of the scenario runs their loops ([`Waits`]).

mod diagnostic;
mod diagnostic_graph;
mod graph;
mod status;

use anyhow::{anyhow, bail, Context};
use clap::Parser;
use graph::Graph;
pub use graph::Waits;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use limbact_experiments::closed_loop::period_count;
use limbact_experiments::{evaluate, ControllerFamily, ExperimentResult, MatrixConfig, Setup};
use limbact_node::runner::LocalBus;
use limbact_node::stamps::period_ns;
use limbact_node::{time_mode_spec, TimeMode};
use limbact_recording::bag::write_bag;
use limbact_recording::checks::check_experiment;
use limbact_report::RunTrace;
use limbact_ros::spec::ParamSpecSet;
use limbact_ros::RosNode;
use limbact_scenario::{Event, NodeSettings, RunPlan, ScenarioConfig, ScenarioCore};
use serde_json::json;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

#[derive(Parser, Debug)]
#[command(
    name = "scenario",
    about = "Runs the experiment matrix on the limbact node graph and writes the results folder"
)]
pub struct Cli {
    /// results folder (created)
    #[arg(long)]
    out: PathBuf,
    /// parameter files with plant_sim, torque_controller and position_controller sections (the ones
    /// the nodes were started with; later files win)
    #[arg(long = "params", default_values = ["params/plant_sim.yaml", "params/torque_controller.yaml", "params/position_controller.yaml"])]
    params: Vec<PathBuf>,
    /// reduced matrix for CI: 1 s chirps at 5 and 50 N·m, steps of 10 and 50 mrad of 0.3 s
    #[arg(long)]
    quick: bool,
    /// run only these experiment ids (comma separated)
    #[arg(long, value_delimiter = ',')]
    only: Vec<String>,
    /// controller families (comma separated: seha, mb, mbff, …); default: every family of the matrix
    #[arg(long, value_delimiter = ',')]
    controllers: Vec<String>,
    /// chirp amplitudes, N·m (comma separated)
    #[arg(long, value_delimiter = ',')]
    chirp_amplitudes_nm: Vec<f64>,
    /// chirp duration, s
    #[arg(long)]
    chirp_duration_s: Option<f64>,
    /// chirp end frequency, Hz
    #[arg(long)]
    chirp_end_frequency_hz: Option<f64>,
    /// step amplitudes, mrad (comma separated)
    #[arg(long, value_delimiter = ',')]
    step_amplitudes_mrad: Vec<f64>,
    /// time after the step instant, s
    #[arg(long)]
    step_duration_s: Option<f64>,
    /// git commit of the code, for summary.json
    #[arg(long, default_value = "unknown")]
    git_commit: String,
    /// whether the work tree had changes, for summary.json
    #[arg(long, default_value = "unknown")]
    git_dirty: String,
    /// give up when the graph makes no progress for this long, s (finite, > 0)
    #[arg(long, default_value_t = 30.0, value_parser = positive_seconds)]
    stall_timeout_s: f64,
    /// no figures, report.md or index.html
    #[arg(long)]
    no_report: bool,
    /// lockstep: send period k+1's reference as soon as period k's state is seen, so the
    /// scenario is off the loop's critical path (3 DDS hops per period of a position run instead
    /// of 4; the same numbers bit for bit; decision 0016). Off by default: on the shared 2-core
    /// machine the loop is CPU-bound and the main job measured slower with it.
    #[arg(long)]
    send_ahead: bool,
    /// skip the diagnostic experiments D-* (issue 16: transparent reach, perturbations and
    /// identification of the arm's impedance, in-process; the relaxed arm only with --quick)
    #[arg(long)]
    no_diagnostic: bool,
    /// run the diagnostic experiments on the node graph (plant_sim with load: arm and
    /// diagnostic_controller, lockstep) instead of in-process
    #[arg(long)]
    diagnostic_graph: bool,
    /// only the diagnostic experiments: no matrix, no report (summary.json and diagnostic/ only)
    #[arg(long)]
    diagnostic_only: bool,
    /// diagnostic families (comma separated: seha, mb, mbff); default: all three
    #[arg(long, value_delimiter = ',')]
    diagnostic_families: Vec<String>,
    /// a setting of the diagnostic study, NAME=VALUE (e.g. protocol.repetitions=2,
    /// arm.stiffness_nm_per_rad=20, gains.mb.transparent.interaction_p=1); repeatable
    #[arg(long = "diagnostic-set")]
    diagnostic_set: Vec<String>,
}

/// A duration option that is not a finite number of seconds above zero.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SecondsError {
    #[error("'{0}' is not a number of seconds")]
    NotANumber(String),
    #[error("{0} s: must be finite, above 0 and at most 1e6 s")]
    OutOfRange(f64),
}

/// A duration option: a finite number of seconds above zero (`Duration::from_secs_f64` panics on
/// anything else). clap's value parser: clap names the option before the error.
fn positive_seconds(text: &str) -> Result<f64, SecondsError> {
    let s: f64 = text
        .trim()
        .parse()
        .map_err(|_| SecondsError::NotANumber(text.to_string()))?;
    if s.is_finite() && s > 0.0 && s <= 1.0e6 {
        Ok(s)
    } else {
        Err(SecondsError::OutOfRange(s))
    }
}

/// The scenario's ROS parameters.
pub fn param_spec() -> ParamSpecSet {
    ParamSpecSet::new().param(time_mode_spec())
}

fn matrix_config(cli: &Cli) -> anyhow::Result<MatrixConfig> {
    let mut m = MatrixConfig::default();
    if cli.quick {
        m.chirp_amplitudes_nm = vec![5.0, 50.0];
        m.chirp_duration_s = 1.0;
        m.step_amplitudes_rad = vec![0.010, 0.050];
        m.step_duration_s = 0.3;
    }
    if !cli.controllers.is_empty() {
        m.controllers = cli
            .controllers
            .iter()
            .map(|c| {
                serde_json::from_value::<ControllerFamily>(json!(c.to_lowercase()))
                    .map_err(|_| anyhow!("--controllers: unknown controller family '{c}'"))
            })
            .collect::<Result<_, _>>()?;
    }
    if !cli.chirp_amplitudes_nm.is_empty() {
        m.chirp_amplitudes_nm = cli.chirp_amplitudes_nm.clone();
    }
    if let Some(d) = cli.chirp_duration_s {
        m.chirp_duration_s = d;
    }
    if let Some(f) = cli.chirp_end_frequency_hz {
        m.chirp_end_frequency_hz = f;
    }
    if !cli.step_amplitudes_mrad.is_empty() {
        m.step_amplitudes_rad = cli.step_amplitudes_mrad.iter().map(|a| a * 1e-3).collect();
    }
    if let Some(d) = cli.step_duration_s {
        m.step_duration_s = d;
    }
    Ok(m)
}

/// The serde spelling of an enum value (the parameter value the nodes take).
fn spelling<T: serde::Serialize + std::fmt::Debug>(v: &T) -> anyhow::Result<String> {
    serde_json::to_value(v)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .with_context(|| format!("the setting {v:?} has no string spelling"))
}

fn settings_for(setup: &Setup) -> anyhow::Result<NodeSettings> {
    Ok(NodeSettings {
        mechanics: spelling(&setup.plant.mechanics)?,
        load: spelling(&setup.plant.load)?,
        torque_mode: spelling(&setup.torque.mode)?,
        position_mode: spelling(&setup.position.mode)?,
    })
}

fn write_file(path: &Path, contents: impl AsRef<[u8]>) -> anyhow::Result<()> {
    std::fs::write(path, contents).with_context(|| format!("cannot write {}", path.display()))
}

/// What to run: the command line read and checked, the parameter files loaded; no DDS yet.
pub struct Plan {
    cli: Cli,
    setup: Setup,
    matrix: MatrixConfig,
    experiments: Vec<limbact_experiments::ExperimentSpec>,
    diagnostic_families: Vec<limbact_control::DiagnosticFamily>,
}

/// Reads the scenario's own arguments (`own`: the command line without the ROS arguments);
/// `None` when it only printed `--help` or `--version`.
pub fn plan(own: Vec<String>) -> anyhow::Result<Option<Plan>> {
    let cli = match Cli::try_parse_from(std::iter::once("scenario".to_string()).chain(own)) {
        Ok(c) => c,
        Err(e)
            if matches!(
                e.kind(),
                clap::error::ErrorKind::DisplayHelp | clap::error::ErrorKind::DisplayVersion
            ) =>
        {
            print!("{e}");
            return Ok(None);
        }
        Err(e) => bail!("{e}"),
    };
    let files: Vec<limbact_params::ParamsFile> = cli
        .params
        .iter()
        .map(limbact_params::ParamsFile::load)
        .collect::<Result<_, _>>()?;
    let setup = Setup::load(&files)?;
    let matrix = matrix_config(&cli)?;
    let mut experiments = matrix.experiments();
    if !cli.only.is_empty() {
        for id in &cli.only {
            if !experiments.iter().any(|e| &e.id == id) {
                let known: Vec<String> = experiments.iter().map(|e| e.id.clone()).collect();
                bail!(
                    "--only: unknown experiment id '{id}' (this matrix has {})",
                    known.join(", ")
                );
            }
        }
        experiments.retain(|e| cli.only.contains(&e.id));
    }
    if cli.diagnostic_only {
        if cli.no_diagnostic {
            bail!("--diagnostic-only and --no-diagnostic: nothing to run");
        }
        experiments.clear();
    } else if experiments.is_empty() {
        bail!("the matrix is empty");
    }
    for e in &experiments {
        check_experiment(e, &setup).context("refused")?;
    }
    // the diagnostic options are refused before any DDS starts
    let diagnostic_families = diagnostic::families(&cli.diagnostic_families)?;
    if !cli.no_diagnostic {
        diagnostic::config(&setup, &cli.diagnostic_set)?;
    }

    Ok(Some(Plan {
        cli,
        setup,
        matrix,
        experiments,
        diagnostic_families,
    }))
}

/// The scenario node with its publishers: connect it once every node of the process has made its
/// publishers.
pub struct Started {
    plan: Plan,
    time_mode: TimeMode,
    period_s: f64,
    period: u64,
    core: ScenarioCore,
    diagnostics: limbact_ros::diagnostics::Diagnostics,
    graph: Option<graph::Unconnected>,
}

/// The scenario with its subscriptions: ready to run.
pub struct Connected {
    started: Started,
    graph: Graph,
}

impl Plan {
    /// Makes the scenario's publishers on `node` (the node named `scenario`, its parameters
    /// declared from [`param_spec`]) and on `bus`.
    pub fn start(self, mut node: RosNode, bus: &LocalBus) -> anyhow::Result<Started> {
        let Plan {
            cli,
            setup,
            experiments,
            ..
        } = &self;
        let time_mode: TimeMode = node
            .params()
            .str("time_mode")?
            .parse()
            .context("time_mode")?;
        if cli.diagnostic_graph && !cli.no_diagnostic && time_mode != TimeMode::Lockstep {
            bail!(
                "--diagnostic-graph runs in lockstep only (the trials must be the in-process periods)"
            );
        }
        let period_s = setup.torque.period_s;
        let period = period_ns(period_s).context("torque_controller")?;
        let plans: Vec<RunPlan> = experiments
            .iter()
            .map(|spec| {
                Ok(RunPlan {
                    spec: spec.clone(),
                    periods: period_count(spec, period_s),
                    settings: settings_for(&setup.for_experiment(spec)).context(spec.id.clone())?,
                })
            })
            .collect::<anyhow::Result<_>>()?;
        let core = ScenarioCore::new(
            ScenarioConfig {
                pacing: limbact_node::runner::pacing(time_mode),
                period_ns: period,
                stall_timeout: Duration::from_secs_f64(cli.stall_timeout_s),
                send_ahead: cli.send_ahead,
            },
            plans,
        );
        let diagnostics = node.diagnostics()?;
        let graph = Graph::publishers(node, time_mode, bus)?;
        Ok(Started {
            plan: self,
            time_mode,
            period_s,
            period,
            core,
            diagnostics,
            graph: Some(graph),
        })
    }
}

impl Started {
    /// Makes the subscriptions: in-process for the topics of nodes on `bus`, DDS for the others.
    pub fn connect(mut self, bus: &LocalBus) -> anyhow::Result<Connected> {
        let graph = self
            .graph
            .take()
            .context("the scenario was connected twice")?
            .connect(bus)?;
        Ok(Connected {
            started: self,
            graph,
        })
    }
}

impl Connected {
    /// Waits for the plant, runs the matrix, writes the results folder; blocks until done. Its
    /// waits are `waits`: sleeps in its own process, the hosted nodes' loops in the container.
    pub fn run(self, waits: Waits) -> anyhow::Result<()> {
        let Connected { started, mut graph } = self;
        graph.wait_by(waits);
        let Started {
            plan,
            time_mode,
            period_s,
            period,
            mut core,
            diagnostics,
            ..
        } = started;
        let Plan {
            cli,
            setup,
            matrix,
            experiments,
            diagnostic_families,
        } = plan;
        eprintln!(
            "scenario: {} experiments, {:?}, namespace {}; waiting for the graph",
            experiments.len(),
            time_mode,
            graph.namespace()
        );
        graph.make_clients(&[
            limbact_scenario::PLANT,
            limbact_scenario::TORQUE_CONTROLLER,
            limbact_scenario::POSITION_CONTROLLER,
        ])?;
        graph.wait_for_plant(&mut core, Duration::from_secs(60))?;

        let runs_dir = cli.out.join("runs");
        std::fs::create_dir_all(&runs_dir)
            .with_context(|| format!("cannot create {}", runs_dir.display()))?;
        let total = core.total_periods();
        let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
        bar.set_style(
            ProgressStyle::with_template(
                "{spinner} [{bar:40}] {percent:>3}% {pos}/{len} periods {msg} ({elapsed})",
            )
            .context("progress bar template")?
            .progress_chars("=> "),
        );
        let started = Instant::now();
        let mut done: u64 = 0;
        let mut results: Vec<ExperimentResult> = Vec::new();
        let mut traces: Vec<RunTrace> = Vec::new();
        let mut lost: Vec<String> = Vec::new();
        let mut status =
            status::MatrixStatus::new(&diagnostics, graph.namespace(), experiments.len());
        while let Some((i, steps)) = core.start() {
            let spec = core.plans()[i].spec.clone();
            let n = core.plans()[i].periods;
            bar.set_message(format!("[{}/{}] {}", i + 1, experiments.len(), spec.id));
            let mut on_event = |e: Event| match e {
                Event::Started { index, id, periods } => status.start(index, &id, periods),
                Event::Progress { done: k, .. } => {
                    bar.set_position(done + k as u64);
                    status.progress(k);
                }
                Event::SamplesLate { .. } => {}
                Event::ArrivedLate {
                    id,
                    after,
                    missing_before,
                } => eprintln!(
                    "{id}: the last samples arrived {} ms after the run's last period{}",
                    after.as_millis(),
                    missing_before
                        .map(|r| format!(
                            " (missing {} ms after it: {r})",
                            limbact_scenario::LOCKSTEP_REPAIR_NOTE.as_millis()
                        ))
                        .unwrap_or_default()
                ),
            };
            core.take_events().into_iter().for_each(&mut on_event);
            let ran = graph
                .prepare(&mut core, &steps)
                .and_then(|()| Ok(core.begin(Instant::now())?))
                .and_then(|()| {
                    let periods_started = Instant::now();
                    let ran = graph.run(&mut core, &spec, &mut on_event)?;
                    Ok((ran, periods_started.elapsed()))
                })
                .with_context(|| spec.id.clone());
            let ((rec, outcome), periods_wall) = match ran {
                Ok(r) => r,
                Err(e) => {
                    status.failed(&format!("{e:#}"));
                    return Err(e);
                }
            };
            let run_start = status.started_at();
            done += n as u64;
            bar.set_position(done);
            if let Err(e) = rec.check_complete() {
                match time_mode {
                    // the core ends a lockstep run only when every sample is in: a recording that
                    // disagrees is a fault of the scenario
                    TimeMode::Lockstep => {
                        let why = format!("{e} (the run's accounting found none lost)");
                        status.samples_lost(&rec, &why);
                        bail!(why);
                    }
                    // the wall clock does not wait: missed periods are reported, not fatal
                    TimeMode::Realtime => {
                        lost.push(format!("{e} ({} samples lost)", outcome.samples_lost()))
                    }
                }
            }
            let (t, r, y) = rec.signals();
            let result = evaluate(&spec, &t, &r, &y);
            let dir = runs_dir.join(&spec.id);
            std::fs::create_dir_all(&dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
            let mut csv = Vec::new();
            rec.write_csv(&mut csv).context("signals.csv")?;
            write_file(&dir.join("signals.csv"), csv)?;
            let bag = write_bag(&dir.join("bag"), &spec.id, &rec.topic_messages()?)?;
            let counts_json =
                json!({"id": spec.id, "periods": rec.periods(), "topics": rec.counts()});
            write_file(
                &dir.join("messages.json"),
                serde_json::to_string_pretty(&counts_json)? + "\n",
            )?;
            let line = format!(
                "[{:>2}/{}] {:<12} {:>6} periods, {:>7} messages recorded, {:.1} s (the periods {:.2} s: {:.1}× real time)",
                i + 1,
                experiments.len(),
                spec.id,
                rec.periods(),
                bag.message_count,
                run_start.elapsed().as_secs_f64(),
                periods_wall.as_secs_f64(),
                rec.periods() as f64 * period_s / periods_wall.as_secs_f64().max(1e-9)
            );
            if bar.is_hidden() {
                eprintln!("{line}");
            } else {
                bar.println(line);
            }
            traces.push(RunTrace {
                spec: spec.clone(),
                time_s: t,
                reference: r,
                output: y,
            });
            status.done(&rec, &result);
            results.push(result);
        }
        bar.finish_and_clear();

        let params = json!({
            "setup": setup,
            "matrix": matrix,
            "experiment_ids": experiments.iter().map(|e| e.id.clone()).collect::<Vec<_>>(),
            "time_mode": spelling(&match time_mode { TimeMode::Lockstep => "lockstep", TimeMode::Realtime => "realtime" })?,
            "period_s": period_s,
            "namespace": graph.namespace(),
            "params_files": cli.params.iter().map(|p| p.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default()).collect::<Vec<_>>(),
        });
        let git = json!({"commit": cli.git_commit, "dirty": cli.git_dirty});
        let mut summary = limbact_recording::summary::summary(git, params, &results)?;
        let diagnostic = if cli.no_diagnostic {
            None
        } else {
            let stall = Duration::from_secs_f64(cli.stall_timeout_s);
            let options = diagnostic::DiagnosticOptions {
                quick: cli.quick,
                sets: &cli.diagnostic_set,
                families: diagnostic_families.clone(),
                graph: cli.diagnostic_graph.then_some((&mut graph, period, stall)),
            };
            let d = diagnostic::run(&setup, &cli.out.join("diagnostic"), options)?;
            summary["diagnostic"] = d.summary.clone();
            Some(d)
        };
        let summary_path = cli.out.join("summary.json");
        write_file(
            &summary_path,
            serde_json::to_string_pretty(&summary)? + "\n",
        )?;
        if !cli.no_report && !cli.diagnostic_only {
            limbact_report::write_report(&cli.out, &summary, &results, &traces)?;
            if let Some(d) = &diagnostic {
                limbact_report::diagnostic_study::add_to_report(&cli.out, "diagnostic", &d.files)?;
            }
        }
        println!("{}", limbact_report::metrics_table(&results));
        if let Some(d) = &diagnostic {
            println!("\n## Diagnostic measurement (D-*)\n\n{}", d.files.table);
        }
        for l in &lost {
            eprintln!("scenario: warning (realtime): {l}");
        }
        status.finish(&cli.out.display().to_string());
        eprintln!(
            "scenario: {} runs, {total} controller periods in {:.1} s wall time; results in {}",
            results.len(),
            started.elapsed().as_secs_f64(),
            cli.out.display()
        );
        Ok(())
    }
}
