//! The cost of DDS Security (issue 27, decision 0022): the same graph secured and unsecured, one
//! after the other in the same run, alternating `--repeats` times. Not a timed test: figures only.
//!
//! ```text
//! cargo build --release --workspace
//! cargo bench --workspace --bench security [-- --realtime-secs 10 --repeats 2]
//! ```
//!
//! * realtime: plant_sim (1 kHz, SEHA, blocked load) + torque_controller (`seha_pi`) fed a constant
//!   torque reference by a probe; the plant's own state→command latency p50 / p99 (median of its 1-s
//!   `/diagnostics` windows) and its missed periods;
//! * lockstep: the main job `scripts/run_experiments.sh --quick -- --only T-MB-50,P-MB-50` (one
//!   container), simulated seconds per wall second.
//!
//! Every participant runs inside a loopback-only namespace this program makes.

use limbact_node::TimeMode;
use limbact_tests::graph::{bin_dir, params_file};
use limbact_tests::probe::{DiagnosticsReader, Reference};
use limbact_tests::security::Keystore;
use limbact_tests::{isolate_process, Graph, Isolation, Probe};
use std::path::Path;
use std::process::ExitCode;
use std::time::{Duration, Instant};

const NS: &str = "/elbow";

fn arg(name: &str, default: f64) -> f64 {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

struct Realtime {
    p50_us: f64,
    p99_us: f64,
    missed: u64,
    periods: u64,
}

fn realtime(secure: Option<&Keystore>, secs: f64) -> Realtime {
    match secure {
        Some(ks) => ks.export("Enforce"),
        None => std::env::remove_var("ROS_SECURITY_ENABLE"),
    }
    let enclave = |n: &str| -> Vec<String> {
        secure
            .map(|_| vec!["--enclave".to_string(), format!("{NS}/{n}")])
            .unwrap_or_default()
    };
    let mut graph = Graph::new(if secure.is_some() { "bsec" } else { "bplain" });
    let mut plant = vec![
        "--params-file".to_string(),
        params_file("plant_sim.yaml"),
        "-r".into(),
        format!("__ns:={NS}"),
        "-p".into(),
        "time_mode:=realtime".into(),
        "-p".into(),
        "mechanics:=seha".into(),
        "-p".into(),
        "load:=blocked".into(),
    ];
    plant.extend(enclave("plant_sim"));
    let mut tc = vec![
        "--params-file".to_string(),
        params_file("torque_controller.yaml"),
        "-r".into(),
        format!("__ns:={NS}"),
        "-p".into(),
        "time_mode:=realtime".into(),
        "-p".into(),
        "mode:=seha_pi".into(),
    ];
    tc.extend(enclave("torque_controller"));
    graph.start(
        "plant_sim",
        &plant.iter().map(String::as_str).collect::<Vec<_>>(),
    );
    graph.start(
        "torque_controller",
        &tc.iter().map(String::as_str).collect::<Vec<_>>(),
    );
    if secure.is_some() {
        std::env::set_var("ROS_SECURITY_ENCLAVE_OVERRIDE", format!("{NS}/probe"));
    }
    let mut probe = Probe::new(NS, TimeMode::Realtime);
    let diag = DiagnosticsReader::new(&mut probe);
    probe.wait_for_plant(Duration::from_secs(60));
    let reference = |_: f64, js: &limbact_msgs::sensor_msgs::JointState| {
        Some(Reference::Torque {
            torque_nm: js.effort[1],
            rate_nm_s: 0.0,
        })
    };
    // warm up until the controller answers, then 1 s more
    for _ in 0..300 {
        if !probe
            .follow(Duration::from_millis(100), reference)
            .1
            .is_empty()
        {
            break;
        }
    }
    probe.follow(Duration::from_secs(1), reference);
    let start = Instant::now();
    let (mut p50, mut p99, mut missed, mut periods) = (Vec::new(), Vec::new(), 0, 0);
    let mut first: Option<(u64, u64)> = None;
    while start.elapsed().as_secs_f64() < secs {
        probe.follow(Duration::from_millis(200), reference);
        let kv = diag.wait_for("plant_sim: actuator", Duration::from_secs(5), |_| true);
        let f = |k: &str| kv.get(k).and_then(|v| v.parse::<f64>().ok());
        p50.extend(f("latency_p50_us"));
        p99.extend(f("latency_p99_us"));
        let now = (
            f("missed_periods").unwrap_or(0.0) as u64,
            f("periods").unwrap_or(0.0) as u64,
        );
        // counted over the measured interval only (a secured start-up takes longer)
        let (m0, p0) = *first.get_or_insert(now);
        missed = now.0.saturating_sub(m0);
        periods = now.1.saturating_sub(p0);
    }
    std::env::remove_var("ROS_SECURITY_ENCLAVE_OVERRIDE");
    drop(probe);
    drop(graph);
    Realtime {
        p50_us: median(p50),
        p99_us: median(p99),
        missed,
        periods,
    }
}

/// Simulated seconds per wall second of the main job's reduced matrix, start-up (discovery, and
/// the handshakes when secured) and report included.
fn lockstep(secure: bool, out: &Path) -> Result<f64, String> {
    let _ = std::fs::remove_dir_all(out);
    std::env::remove_var("ROS_SECURITY_ENABLE");
    let mut c = std::process::Command::new(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/run_experiments.sh"),
    );
    c.arg("--quick").arg("--out").arg(out);
    if secure {
        c.arg("--secure");
    }
    c.args(["--", "--only", "T-MB-50,P-MB-50"])
        .env("LIMBACT_BIN_DIR", bin_dir())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null());
    let start = Instant::now();
    let st = c.status().map_err(|e| e.to_string())?;
    let wall = start.elapsed().as_secs_f64();
    if !st.success() {
        return Err(format!("run_experiments.sh (secure {secure}) failed"));
    }
    let mut periods = 0u64;
    for id in ["T-MB-50", "P-MB-50"] {
        let csv = std::fs::read_to_string(out.join(format!("runs/{id}/signals.csv")))
            .map_err(|e| e.to_string())?;
        periods += csv.lines().count().saturating_sub(1) as u64;
    }
    Ok(periods as f64 * 1e-3 / wall)
}

fn main() -> ExitCode {
    match isolate_process("secbench") {
        Ok(Isolation::Inside) => {}
        Ok(Isolation::RanInChild(status)) => {
            return if status.success() {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            }
        }
        Err(e) => {
            eprintln!("security bench: {e}");
            return ExitCode::FAILURE;
        }
    }
    let secs = arg("--realtime-secs", 10.0);
    let repeats = arg("--repeats", 2.0) as usize;
    let ks = Keystore::create("bench");
    ks.add_enclave("/elbow/probe", "scenario", None);
    let base = std::env::temp_dir().join(format!("limbact-secbench-{}", std::process::id()));
    println!("| run | setup | realtime state→command p50 | p99 | missed periods | lockstep job rate (× real time, start-up included) |");
    println!("| --- | --- | --- | --- | --- | --- |");
    for i in 1..=repeats {
        for secure in [false, true] {
            let rt = realtime(secure.then_some(&ks), secs);
            let rate = match lockstep(secure, &base.join(format!("{i}-{secure}"))) {
                Ok(r) => format!("{r:.2}"),
                Err(e) => e,
            };
            println!(
                "| {i} | {} | {:.0} µs | {:.0} µs | {} of {} | {rate} |",
                if secure { "secured" } else { "unsecured" },
                rt.p50_us,
                rt.p99_us,
                rt.missed,
                rt.periods
            );
        }
    }
    let _ = std::fs::remove_dir_all(&base);
    ExitCode::SUCCESS
}
