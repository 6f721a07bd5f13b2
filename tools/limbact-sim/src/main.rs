//! `limbact-sim`: the offline runner. No DDS: the closed loop runs in this process.
//!
//! ```text
//! limbact-sim experiment --id T-MB-50 [--params FILE]... --out DIR
//! limbact-sim experiment --id all --out DIR
//! limbact-sim replay --params FILE --mechanics seha|rigid --load free|blocked \
//!                    --input IN.csv --output OUT.csv [--compare MEASURED.csv]
//! ```

#[allow(unused_imports)]
use anyhow::{anyhow, Context};
mod beyond_cli;
mod diagnostic_cli;
mod ethercat_cli;
mod replay;
mod table;
mod tune;

use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use limbact_experiments::{run_experiment, MatrixConfig, Setup};
use limbact_hydraulics::{LoadCondition, Mechanics};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "limbact-sim",
    version,
    about = "Offline runner of the Limbact elbow model and controllers (no DDS)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run one experiment of the matrix (or `all`) with the closed loop in-process.
    Experiment {
        /// experiment id (T-SEHA-5 … P-MB-200) or `all`
        #[arg(long)]
        id: String,
        /// ROS 2 parameter files (plant_sim, torque_controller, position_controller sections); later files win.
        /// Without any, the reference parameters (= params/*.yaml) are used.
        #[arg(long = "params")]
        params: Vec<PathBuf>,
        /// output folder (created)
        #[arg(long)]
        out: PathBuf,
        /// chirp length in seconds (default 10)
        #[arg(long)]
        chirp_duration: Option<f64>,
        /// length of a position step's record after the step, s (default 1.5)
        #[arg(long)]
        step_duration: Option<f64>,
        /// position structure of the SEHA column: seha_pi (the paper's) or seha_cascade
        #[arg(long, default_value = "seha_pi")]
        seha_position_mode: limbact_control::PositionMode,
    },
    /// Grid-search gains on one experiment (how the gains in params/ were found), or on several
    /// position steps at once (comma-separated ids, ranked by their worst step).
    Tune {
        /// experiment id, or several position-step ids separated by commas
        #[arg(long)]
        id: String,
        #[arg(long = "params")]
        params: Vec<PathBuf>,
        /// NAME=V1,V2,… with NAME a dotted field of the setup, e.g. torque.mb.pressure_pi.p (repeatable)
        #[arg(long = "set", required = true)]
        set: Vec<String>,
        /// position steps: candidates above this overshoot ratio rank last
        #[arg(long, default_value_t = 1.2)]
        max_overshoot: f64,
        /// several position steps: candidates with a step rising slower than this rank last, ms
        #[arg(long, default_value_t = 100.0)]
        max_rise_ms: f64,
        #[arg(long)]
        chirp_duration: Option<f64>,
        #[arg(long)]
        step_duration: Option<f64>,
        #[arg(long, default_value = "seha_pi")]
        seha_position_mode: limbact_control::PositionMode,
    },
    /// The controller beyond the paper (MBFF): comparison on the reference plant and robustness to
    /// ±20 % plant parameters and sensor noise (issue 7 item 3).
    Robustness {
        #[arg(long = "params")]
        params: Vec<PathBuf>,
        /// output folder (created): comparison.csv, robustness.csv, robustness.md
        #[arg(long)]
        out: PathBuf,
    },
    /// Design study of MBFF: 50 mrad rise and 5 Hz tracking against hose length and supply pressure
    /// (issue 7 item 4).
    Study {
        #[arg(long = "params")]
        params: Vec<PathBuf>,
        /// output folder (created): study.csv, study.md, study.svg
        #[arg(long)]
        out: PathBuf,
        /// hose lengths, m (default 1,2,3,4)
        #[arg(long, value_delimiter = ',')]
        hose_lengths: Option<Vec<f64>>,
        /// supply pressures, MPa (default 5,7,10,14)
        #[arg(long, value_delimiter = ',')]
        supply_mpa: Option<Vec<f64>>,
    },
    /// Issue 23 item 4: every family on the supply ±20 %, hose ×1.5 and friction ×1.5 plants (gains
    /// and controller model kept): rise times, overshoot, 5 Hz chirp gain, stability.
    Sweep {
        #[arg(long = "params")]
        params: Vec<PathBuf>,
        /// output folder (created): sweep.md, robustness.json
        #[arg(long)]
        out: PathBuf,
    },
    /// The physics bound on the step rise (issue 23): open-loop bang-bang (full valve on, then full
    /// reverse at the latest switch that does not overshoot) on the rigid plant, per step size.
    Bound {
        #[arg(long = "params")]
        params: Vec<PathBuf>,
        /// step sizes, mrad (default 10,25,50,100,200)
        #[arg(long, value_delimiter = ',', default_value = "10,25,50,100,200")]
        steps_mrad: Vec<f64>,
    },
    /// The diagnostic measurement (issue 16): a human forearm on the load, transparent reach,
    /// ramp-and-hold perturbations, identification of J, B, K and the reflex delay, per family.
    Diagnostic {
        #[arg(long = "params")]
        params: Vec<PathBuf>,
        /// output folder (created): diagnostic.md, diagnostic.json, <condition>/<family>/*.csv
        #[arg(long)]
        out: PathBuf,
        /// NAME=VALUE on the study's config (gains.seha.transparent.interaction_p=2, arm.…,
        /// protocol.…); repeatable
        #[arg(long = "set")]
        set: Vec<String>,
        /// families (default all three)
        #[arg(long, value_delimiter = ',', default_value = "seha,mb,mbff")]
        families: Vec<String>,
        /// the relaxed arm only (no robustness conditions)
        #[arg(long)]
        nominal_only: bool,
    },
    /// Emulated EtherCAT segment of the reference rig (the plant behind Beckhoff-terminal
    /// SubDevices) on a raw socket: a dry run of joint_driver without hardware.
    Ethercat(ethercat_cli::EthercatArgs),
    /// Run the plant open loop on a recorded valve input.
    Replay {
        /// parameter file with a plant_sim section
        #[arg(long = "params")]
        params: Option<PathBuf>,
        #[arg(long)]
        mechanics: Mechanics,
        #[arg(long)]
        load: LoadCondition,
        /// CSV with header and columns t,u (s, V); u is held between rows
        #[arg(long)]
        input: PathBuf,
        /// CSV written with one row per input row
        #[arg(long)]
        output: PathBuf,
        /// measured CSV (any subset of the output columns) to compare with: RMS error and VAF per signal
        #[arg(long)]
        compare: Option<PathBuf>,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Experiment {
            id,
            params,
            out,
            chirp_duration,
            step_duration,
            seha_position_mode,
        } => experiment(
            &id,
            &params,
            &out,
            matrix_config(chirp_duration, step_duration, seha_position_mode),
        ),
        Command::Tune {
            id,
            params,
            set,
            max_overshoot,
            max_rise_ms,
            chirp_duration,
            step_duration,
            seha_position_mode,
        } => tune_cmd(
            &id,
            &params,
            &set,
            (max_overshoot, max_rise_ms * 1e-3),
            matrix_config(chirp_duration, step_duration, seha_position_mode),
        ),
        Command::Robustness { params, out } => {
            load_setup(&params).and_then(|s| beyond_cli::robustness(&s, &out))
        }
        Command::Study {
            params,
            out,
            hose_lengths,
            supply_mpa,
        } => study_cmd(&params, &out, hose_lengths, supply_mpa),
        Command::Diagnostic {
            params,
            out,
            set,
            families,
            nominal_only,
        } => diagnostic_cmd(&params, &out, &set, &families, nominal_only),
        Command::Bound { params, steps_mrad } => bound_cmd(&params, &steps_mrad),
        Command::Sweep { params, out } => sweep_cmd(&params, &out),
        Command::Ethercat(args) => ethercat_cli::run(args),
        Command::Replay {
            params,
            mechanics,
            load,
            input,
            output,
            compare,
        } => replay::run(
            params.as_deref(),
            mechanics,
            load,
            &input,
            &output,
            compare.as_deref(),
        ),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("limbact-sim: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn diagnostic_cmd(
    params: &[PathBuf],
    out: &Path,
    set: &[String],
    families: &[String],
    nominal_only: bool,
) -> anyhow::Result<()> {
    let setup = load_setup(params)?;
    let families = families
        .iter()
        .map(|f| match f.as_str() {
            "seha" => Ok(limbact_control::DiagnosticFamily::Seha),
            "mb" => Ok(limbact_control::DiagnosticFamily::Mb),
            "mbff" => Ok(limbact_control::DiagnosticFamily::Mbff),
            _ => Err(anyhow!("--families: '{f}' is not seha, mb or mbff")),
        })
        .collect::<Result<Vec<_>, _>>()?;
    diagnostic_cli::run(&setup, out, set, &families, nominal_only)
}

fn sweep_cmd(params: &[PathBuf], out: &Path) -> anyhow::Result<()> {
    let setup = load_setup(params)?;
    let matrix = MatrixConfig::default();
    let rows = limbact_experiments::beyond::gain_change_sweep(&setup, &matrix)?;
    let md = limbact_report::robustness::sweep_table(&rows, &matrix).markdown();
    std::fs::create_dir_all(out).with_context(|| format!("{}: cannot create", out.display()))?;
    std::fs::write(out.join("sweep.md"), &md)
        .with_context(|| format!("{}", out.join("sweep.md").display()))?;
    std::fs::write(
        out.join("robustness.json"),
        serde_json::to_string_pretty(&rows)? + "\n",
    )
    .with_context(|| format!("{}", out.join("robustness.json").display()))?;
    print!("{md}");
    println!("results in {}", out.display());
    Ok(())
}

fn bound_cmd(params: &[PathBuf], steps_mrad: &[f64]) -> anyhow::Result<()> {
    let setup = load_setup(params)?;
    println!("bang-bang bound (rigid, free load; ±u_max, latest switch without overshoot)");
    println!(
        "{:>10}  {:>9}  {:>8}  {:>6}",
        "step mrad", "switch ms", "rise ms", "peak"
    );
    for &s in steps_mrad {
        let b = limbact_experiments::bound::bang_bang_bound(&setup.plant, s * 1e-3)?;
        println!(
            "{s:>10}  {:>9.1}  {:>8}  {:>6.3}",
            b.switch_s * 1e3,
            b.rise_time_s
                .map_or("-".into(), |r| format!("{:.1}", r * 1e3)),
            b.peak_ratio
        );
    }
    Ok(())
}

pub fn load_setup(params: &[PathBuf]) -> anyhow::Result<Setup> {
    let files = params
        .iter()
        .map(limbact_params::ParamsFile::load)
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Setup::load(&files)?)
}

fn tune_cmd(
    id: &str,
    params: &[PathBuf],
    set: &[String],
    (max_overshoot, max_rise_s): (f64, f64),
    matrix: anyhow::Result<MatrixConfig>,
) -> anyhow::Result<()> {
    let setup = load_setup(params)?;
    let matrix = matrix?;
    let specs = id
        .split(',')
        .map(|one| {
            matrix
                .find(one.trim())
                .ok_or_else(|| anyhow!("unknown experiment id '{one}'"))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let axes = set
        .iter()
        .map(|s| tune::parse_axis(s))
        .collect::<Result<Vec<_>, _>>()?;
    if let [spec] = specs.as_slice() {
        print!("{}", tune::run(spec, &setup, &axes, max_overshoot)?);
    } else {
        print!(
            "{}",
            tune::run_many(&specs, &setup, &axes, max_overshoot, max_rise_s)?
        );
    }
    Ok(())
}

fn study_cmd(
    params: &[PathBuf],
    out: &Path,
    hose_lengths: Option<Vec<f64>>,
    supply_mpa: Option<Vec<f64>>,
) -> anyhow::Result<()> {
    let setup = load_setup(params)?;
    let hoses = hose_lengths.unwrap_or_else(|| beyond_cli::STUDY_HOSE_LENGTHS_M.to_vec());
    let supplies: Vec<f64> = match supply_mpa {
        Some(v) => v.iter().map(|p| p * 1e6).collect(),
        None => beyond_cli::STUDY_SUPPLY_PRESSURES_PA.to_vec(),
    };
    if hoses.is_empty() || hoses.iter().any(|l| !(l.is_finite() && *l > 0.0)) {
        return Err(anyhow!("--hose-lengths must be positive numbers of metres"));
    }
    if supplies.is_empty() || supplies.iter().any(|p| !(p.is_finite() && *p > 0.0)) {
        return Err(anyhow!("--supply-mpa must be positive numbers of MPa"));
    }
    beyond_cli::study(&setup, out, &hoses, &supplies)
}

fn matrix_config(
    chirp_duration: Option<f64>,
    step_duration: Option<f64>,
    seha_position_mode: limbact_control::PositionMode,
) -> anyhow::Result<MatrixConfig> {
    if matches!(
        seha_position_mode,
        limbact_control::PositionMode::MbCascade | limbact_control::PositionMode::MbTrajectory
    ) {
        return Err(anyhow!(
            "--seha-position-mode must be seha_pi or seha_cascade"
        ));
    }
    let mut matrix = MatrixConfig {
        seha_position_mode,
        ..MatrixConfig::default()
    };
    if let Some(d) = chirp_duration {
        if !(d.is_finite() && d > 0.0) {
            return Err(anyhow!("--chirp-duration must be > 0 s, got {d}"));
        }
        matrix.chirp_duration_s = d;
    }
    if let Some(d) = step_duration {
        if !(d.is_finite() && d > 0.0) {
            return Err(anyhow!("--step-duration must be > 0 s, got {d}"));
        }
        matrix.step_duration_s = d;
    }
    Ok(matrix)
}

fn experiment(
    id: &str,
    params: &[PathBuf],
    out: &Path,
    matrix: anyhow::Result<MatrixConfig>,
) -> anyhow::Result<()> {
    let setup = load_setup(params)?;
    let matrix = matrix?;
    let specs = if id == "all" {
        matrix.experiments()
    } else {
        let ids: Vec<String> = matrix.experiments().into_iter().map(|e| e.id).collect();
        vec![matrix.find(id).ok_or_else(|| {
            anyhow!(
                "unknown experiment id '{id}'; known: all, {}",
                ids.join(", ")
            )
        })?]
    };
    std::fs::create_dir_all(out).with_context(|| format!("{}: cannot create", out.display()))?;
    let total_periods: u64 = specs
        .iter()
        .map(|s| (s.duration_s / setup.torque.period_s).round() as u64)
        .sum();
    let bar = ProgressBar::new(total_periods);
    bar.set_style(
        ProgressStyle::with_template("{spinner} [{bar:40}] {percent:>3}% {msg} ({elapsed})")?
            .progress_chars("=> "),
    );
    let mut results = Vec::new();
    let mut done_before = 0u64;
    for spec in &specs {
        bar.set_message(spec.id.clone());
        let run = run_experiment(spec, &setup, |done, _| {
            bar.set_position(done_before + done as u64)
        })
        .with_context(|| spec.id.to_string())?;
        done_before += run.samples.len() as u64;
        bar.set_position(done_before);
        let dir = out.join(&spec.id);
        std::fs::create_dir_all(&dir).with_context(|| format!("{}", dir.display()))?;
        let csv_path = dir.join("signals.csv");
        let mut f = std::io::BufWriter::new(
            std::fs::File::create(&csv_path).with_context(|| format!("{}", csv_path.display()))?,
        );
        limbact_experiments::record::write_csv(&run, &mut f)
            .with_context(|| format!("{}", csv_path.display()))?;
        let metrics_path = dir.join("metrics.json");
        let json = serde_json::to_string_pretty(&run.result)?;
        std::fs::write(&metrics_path, json + "\n")
            .with_context(|| format!("{}", metrics_path.display()))?;
        results.push(run.result);
    }
    bar.finish_and_clear();
    let all = serde_json::json!({ "params": setup, "experiments": results });
    let path = out.join("metrics.json");
    std::fs::write(&path, serde_json::to_string_pretty(&all)? + "\n")
        .with_context(|| format!("{}", path.display()))?;
    print!("{}", table::render(&results));
    println!("results in {}", out.display());
    Ok(())
}
