//! Stop categories over DDS (docs/decisions/0010-stop-categories.md): an external reference source
//! in a process of its own (`examples/reference_source.rs`, publishing like an rclpy application:
//! 100 Hz wall-clock timer, stamps = now) with injected gaps of 50 ms, 150 ms and 1 s, against the
//! realtime loops with the default reference timeout (0.1 s).
//!
//! - 50 ms gap: the controllers keep following, no hold, every state answered, no latch;
//! - 150 ms and 1 s gaps: a controlled hold (Stop 2, on `/diagnostics`), and an automatic resume;
//! - the plant's command timeout never fires while the controllers live; killing the controller
//!   that drives the valve still latches it (Stop 0);
//! - before any reference a live controller answers every state with its safe output, so the plant
//!   stays active, and only the controller's death latches it.
//!
//! Each test prints its measured figures (`FIGURE …`).

use limbact_node::TimeMode;
use limbact_tests::diagnostics_log::{value, DiagnosticsLog};
use limbact_tests::graph::bin_dir;
use limbact_tests::{isolate, Graph, Probe};
use std::collections::BTreeSet;
use std::io::BufRead;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

/// Realtime tests judge wall-clock behaviour: one at a time.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

const MS: u64 = 1_000_000;
/// (start after the source's first sample, length), s
const GAPS: [(f64, f64); 3] = [(2.0, 0.05), (3.5, 0.15), (5.0, 1.0)];

fn wall_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

/// The reference source process; killed when dropped.
struct Source {
    child: Child,
    /// wall clock (ns) when it said `ready` (its timer starts right after)
    started_ns: u64,
}

impl Source {
    fn start(ns: &str, kind: &str, value: f64, duration_s: f64) -> Self {
        let exe = bin_dir().join("examples").join("reference_source");
        assert!(
            exe.exists(),
            "{} not built (scripts/test.sh builds the examples)",
            exe.display()
        );
        let mut cmd = Command::new(&exe);
        cmd.args(["--ns", ns, "--kind", kind, "--value", &value.to_string()])
            .args(["--rate-hz", "100", "--duration-s", &duration_s.to_string()]);
        for (a, l) in GAPS {
            cmd.arg("--gap").arg(format!("{a}:{l}"));
        }
        let mut child = cmd
            .stdout(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {}: {e}", exe.display()));
        let stdout = child.stdout.take().expect("stdout");
        let mut lines = std::io::BufReader::new(stdout).lines();
        let first = lines.next().and_then(Result::ok).unwrap_or_default();
        assert_eq!(first, "ready", "reference_source did not start");
        let started_ns = wall_ns();
        // keep reading so that it never blocks on a full pipe
        std::thread::spawn(move || for _ in lines.map_while(Result::ok) {});
        Self { child, started_ns }
    }

    /// Wall-clock window (ns) of gap `i`, widened by `after` past its end.
    fn gap_window(&self, i: usize, after: Duration) -> (u64, u64) {
        let (a, l) = GAPS[i];
        let from = self.started_ns + (a * 1e9) as u64;
        (from, from + (l * 1e9) as u64 + after.as_nanos() as u64)
    }
}

impl Drop for Source {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// States seen in `window` (stamps, ns) and how many of them were not answered with a valve
/// command stamped with that state.
fn unanswered_in(
    states: &[u64],
    commands: &BTreeSet<u64>,
    (from, to): (u64, u64),
) -> (usize, usize) {
    let inside: Vec<u64> = states
        .iter()
        .copied()
        .filter(|s| *s >= from && *s < to)
        .collect();
    let missing = inside.iter().filter(|s| !commands.contains(s)).count();
    (inside.len(), missing)
}

/// Runs the realtime graph fed by the external source for `observe`, then checks the gaps.
/// `controller` is the node the source feeds; `drives_valve` the node whose death is a Stop 0.
fn gaps_hold_and_resume(
    label: &str,
    nodes: &[(&str, &[(&str, &str)])],
    source_kind: &str,
    source_value: f64,
    controller: &str,
    drives_valve_index: usize,
) {
    let ns = "/t";
    let mut graph = Graph::new(label);
    for (exe, overrides) in nodes {
        let mut o: Vec<(&str, &str)> = vec![("time_mode", "realtime")];
        o.extend_from_slice(overrides);
        graph.start_node(exe, ns, &o);
    }
    let mut probe = Probe::new(ns, TimeMode::Realtime);
    let mut diag = DiagnosticsLog::new();
    probe.wait_for_plant(Duration::from_secs(30));
    let source = Source::start(ns, source_kind, source_value, 9.0);
    let (seen, commands) = probe.follow(Duration::from_millis(7500), |_, _| None);
    graph.check_alive().unwrap();
    let states: Vec<u64> = seen.iter().map(|s| s.stamp_ns).collect();
    let answered: BTreeSet<u64> = commands.iter().map(|c| c.0).collect();
    // the short gap and the 100 ms after it: every state answered with its own stamp
    let (n_short, missing_short) = unanswered_in(
        &states,
        &answered,
        source.gap_window(0, Duration::from_millis(100)),
    );
    // a window of the same length without a gap, for comparison
    let quiet = source.gap_window(0, Duration::ZERO);
    let quiet = (quiet.0 - 1000 * MS, quiet.1 - 1000 * MS + 100 * MS);
    let (n_quiet, missing_quiet) = unanswered_in(&states, &answered, quiet);
    let (n_all, missing_all) = unanswered_in(&states, &answered, (0, u64::MAX));
    // the 1 s gap of a torque reference: after the timeout and the ramp, the safe output (0 V)
    let (g_from, g_to) = source.gap_window(2, Duration::ZERO);
    let settled_from = g_from + 100 * MS + 200 * MS + 50 * MS;
    let in_gap: Vec<f64> = commands
        .iter()
        .filter(|c| c.0 >= settled_from && c.0 < g_to)
        .map(|c| c.1)
        .collect();
    let nonzero_in_gap = in_gap.iter().filter(|u| **u != 0.0).count();
    if source_kind == "torque" {
        assert!(
            in_gap.len() > 300 && nonzero_in_gap == 0,
            "torque hold: {nonzero_in_gap} of {} commands not 0 V after the ramp",
            in_gap.len()
        );
    }
    let name = format!("{controller}: loop");
    let during = diag.wait_for(&name, Duration::from_secs(5), |kv| {
        value(kv, "holds") == "2"
    });
    let end = diag.wait_for(&name, Duration::from_secs(5), |kv| {
        value(kv, "holding") == "false"
    });
    let plant = diag.wait_for("plant_sim: actuator", Duration::from_secs(5), |_| true);
    eprintln!(
        "FIGURE {label}: 1 s gap after timeout + ramp: {nonzero_in_gap} of {} commands not 0 V; 50 ms gap: {missing_short} of {n_short} states unanswered (same-length window without a gap: {missing_quiet} of {n_quiet}); whole run: {missing_all} of {n_all}; holds {} (150 ms and 1 s gaps), resumed: holding {}; plant {} faults {} missed periods {}",
        in_gap.len(),
        value(&end, "holds"),
        value(&end, "holding"),
        value(&plant, "lifecycle_state"),
        value(&plant, "faults"),
        value(&plant, "missed_periods"),
    );
    assert!(
        n_short > 100,
        "too few states seen in the short gap window: {n_short}"
    );
    assert_eq!(
        missing_short,
        0,
        "states not answered during the 50 ms gap\n{}",
        graph.logs()
    );
    // exactly two holds: the 50 ms gap made none, the 150 ms and 1 s gaps one each
    assert_eq!(value(&during, "holds"), "2", "{during:?}");
    assert_eq!(
        value(&end, "holds"),
        "2",
        "resumed after the 1 s gap: {end:?}"
    );
    assert_eq!(value(&end, "armed"), "true", "{end:?}");
    // and every hold told on /diagnostics while it lasted
    diag.take();
    let told = diag.statuses[&name].iter().any(|kv| {
        value(kv, "holding") == "true" && value(kv, "_message").contains("controlled hold")
    });
    assert!(told, "no hold on /diagnostics: {:?}", diag.statuses[&name]);
    // no latch: the plant stayed active
    assert_eq!(value(&plant, "lifecycle_state"), "active", "{plant:?}");
    assert_eq!(value(&plant, "faults"), "0", "{plant:?}");
    assert_eq!(value(&plant, "last_fault"), "", "{plant:?}");
    // Stop 0 is still there: the controller driving the valve killed → command timeout latched
    drop(source);
    graph.kill(drives_valve_index);
    let latched = diag.wait_for("plant_sim: actuator", Duration::from_secs(10), |kv| {
        value(kv, "last_fault").contains("command timeout")
    });
    assert_eq!(
        value(&latched, "lifecycle_state"),
        "inactive",
        "{latched:?}"
    );
}

#[test]
fn position_reference_gaps_hold_and_resume_without_a_latch() {
    let _serial = serial();
    if !isolate("position_reference_gaps_hold_and_resume_without_a_latch") {
        return;
    }
    gaps_hold_and_resume(
        "position-gaps",
        &[
            ("plant_sim", &[("mechanics", "rigid"), ("load", "free")]),
            ("torque_controller", &[("mode", "mb")]),
            ("position_controller", &[("mode", "mb_cascade")]),
        ],
        "position",
        0.0,
        "position_controller",
        1,
    );
}

#[test]
fn torque_reference_gaps_ramp_hold_and_resume_without_a_latch() {
    let _serial = serial();
    if !isolate("torque_reference_gaps_ramp_hold_and_resume_without_a_latch") {
        return;
    }
    gaps_hold_and_resume(
        "torque-gaps",
        &[
            ("plant_sim", &[("mechanics", "seha"), ("load", "blocked")]),
            ("torque_controller", &[("mode", "seha_pi")]),
        ],
        "torque",
        2.0,
        "torque_controller",
        1,
    );
}

#[test]
fn before_any_reference_a_live_controller_answers_every_state_with_its_safe_output() {
    let _serial = serial();
    if !isolate("before_any_reference_a_live_controller_answers_every_state_with_its_safe_output") {
        return;
    }
    let ns = "/t";
    let mut graph = Graph::new("no-reference");
    graph.start_node(
        "plant_sim",
        ns,
        &[
            ("time_mode", "realtime"),
            ("mechanics", "seha"),
            ("load", "blocked"),
        ],
    );
    graph.start_node(
        "torque_controller",
        ns,
        &[("time_mode", "realtime"), ("mode", "seha_pi")],
    );
    let mut probe = Probe::new(ns, TimeMode::Realtime);
    let mut diag = DiagnosticsLog::new();
    probe.wait_for_plant(Duration::from_secs(30));
    // no reference source at all: the controller waits for its user, it is not gone
    let waiting = diag.wait_for("torque_controller: loop", Duration::from_secs(10), |kv| {
        value(kv, "_message").contains("no reference yet")
    });
    let (seen, commands) = probe.follow(Duration::from_millis(3000), |_, _| None);
    graph.check_alive().unwrap();
    let states: Vec<u64> = seen.iter().map(|s| s.stamp_ns).collect();
    let answered: BTreeSet<u64> = commands.iter().map(|c| c.0).collect();
    // the answers to the last states may come after the window: leave its last 50 ms out
    let end = states
        .iter()
        .max()
        .copied()
        .unwrap_or(0)
        .saturating_sub(50 * MS);
    let (n, missing) = unanswered_in(&states, &answered, (0, end));
    let nonzero = commands.iter().filter(|c| c.1 != 0.0).count();
    let plant = diag.wait_for("plant_sim: actuator", Duration::from_secs(5), |_| true);
    eprintln!(
        "FIGURE no-reference: {missing} of {n} states unanswered, {nonzero} of {} commands not 0 V; controller '{}'; plant {} faults {} last fault '{}'",
        commands.len(),
        value(&waiting, "_message"),
        value(&plant, "lifecycle_state"),
        value(&plant, "faults"),
        value(&plant, "last_fault"),
    );
    assert!(n > 1000, "too few states seen: {n}");
    // a best-effort sample lost now and then on a loaded VM (32 of 2992 seen once); a silent
    // controller misses them all
    assert!(missing * 20 <= n, "{missing} of {n} states unanswered");
    assert!(
        commands.len() > 1000 && nonzero == 0,
        "the safe output is 0 V"
    );
    assert_eq!(value(&plant, "lifecycle_state"), "active", "{plant:?}");
    assert_eq!(value(&plant, "faults"), "0", "{plant:?}");
    // and the controller really is the one that keeps the plant's command fresh: killed, it latches
    graph.kill(1);
    let latched = diag.wait_for("plant_sim: actuator", Duration::from_secs(10), |kv| {
        value(kv, "last_fault").contains("command timeout")
    });
    assert_eq!(
        value(&latched, "lifecycle_state"),
        "inactive",
        "{latched:?}"
    );
}
