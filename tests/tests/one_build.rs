//! One build for everything (issue 29 item 3, decision 0019): after the test command's build
//! (`scripts/build.sh`, which `scripts/test.sh` runs before `cargo test`), the main job
//! `scripts/run_experiments.sh --quick` builds with the same command and Cargo compiles nothing:
//! no `Compiling` line, every workspace crate fresh. Before, it built `-p plant_sim -p …`, whose
//! feature resolution differs from the workspace's, and spent minutes compiling again.
//!
//! The job runs one experiment of the quick matrix (`--only T-MB-5`, no report): what is tested is
//! the build step and that the job then starts. Prints the seconds from the job's start (right
//! after the workspace build) to its build check done, to the scenario waiting for the graph, and
//! to its first run done (`FIGURE …`). DDS stays in the test's loopback-only namespace.

use limbact_tests::isolate;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Instant;

#[test]
fn the_main_job_after_the_workspace_build_compiles_nothing() {
    if !isolate("the_main_job_after_the_workspace_build_compiles_nothing") {
        return;
    }
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let out = std::env::temp_dir().join(format!("limbact-one-build-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let mut command = Command::new(repo.join("scripts/run_experiments.sh"));
    // as from a shell: without what `cargo test` sets for its test programs (CARGO_PKG_NAME, …).
    // Build scripts that read them (ring's) declare them with rerun-if-env-changed, so under their
    // values here Cargo would run those build scripts again and compile what depends on them
    for (name, _) in std::env::vars_os() {
        let name = name.to_string_lossy().into_owned();
        let cargo_set = name == "CARGO"
            || (name.starts_with("CARGO_")
                && !matches!(name.as_str(), "CARGO_HOME" | "CARGO_TARGET_DIR"));
        if cargo_set || name == "OUT_DIR" {
            command.env_remove(&name);
        }
    }
    let start = Instant::now();
    let mut child = command
        .args(["--quick", "--out"])
        .arg(&out)
        .args(["--", "--only", "T-MB-5", "--no-report", "--no-diagnostic"])
        // the script must build (and so check) itself, not take a given binary folder
        .env_remove("LIMBACT_BIN_DIR")
        .env_remove("LIMBACT_EXPERIMENTS_INSIDE")
        .current_dir(&repo)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start scripts/run_experiments.sh");
    let stderr = child.stderr.take().expect("stderr");
    let mut lines = Vec::new();
    let (mut built, mut waiting, mut first_run) = (None, None, None);
    for line in BufReader::new(stderr).lines().map_while(Result::ok) {
        let t = start.elapsed().as_secs_f64();
        if built.is_none() && line.trim_start().starts_with("Finished") {
            built = Some(t);
        }
        if waiting.is_none() && line.contains("waiting for the graph") {
            waiting = Some(t);
        }
        if first_run.is_none() && line.starts_with("[ 1/") {
            first_run = Some(t);
        }
        lines.push(line);
    }
    let status = child.wait().expect("wait");
    let text = lines.join("\n");
    assert!(status.success(), "the job failed ({status}):\n{text}");
    let compiled: Vec<&String> = lines
        .iter()
        .filter(|l| l.trim_start().starts_with("Compiling"))
        .collect();
    assert!(
        compiled.is_empty(),
        "Cargo compiled {} crates again after the workspace build:\n{text}",
        compiled.len()
    );
    let built =
        built.unwrap_or_else(|| panic!("the job did not build (no Finished line):\n{text}"));
    let first_run = first_run.unwrap_or_else(|| panic!("no run done:\n{text}"));
    eprintln!(
        "FIGURE from the end of the workspace build: the job's build check done in {built:.1} s, \
         the scenario waiting for the graph at {:.1} s, its first run (1000 lockstep periods) done \
         at {first_run:.1} s",
        waiting.unwrap_or(f64::NAN)
    );
    let _ = std::fs::remove_dir_all(&out);
}
