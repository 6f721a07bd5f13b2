//! Loopback-only network namespaces for DDS tests (no DDS in here).
//!
//! A test calls [`isolate`] first. Outside such a namespace it creates one (lo up, multicast on,
//! 224.0.0.0/4 routed to lo), re-runs only itself inside it (this test binary, `--exact NAME`),
//! deletes the namespace, and requires from the child's libtest output that **exactly one test
//! ran and passed** (a renamed test or a typo in the name runs 0 tests, which libtest reports as
//! success); inside, it returns `true` and the test body runs. Every participant is also restricted
//! to loopback by `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`.
//!
//! Shared by the process-level tests (`limbact_tests`) and the DDS tests of `limbact_ros`.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};

/// Set in the child: "you are inside the namespace the parent made".
pub const INSIDE: &str = "LIMBACT_IN_TEST_NETNS";

/// What went wrong making the namespace or running the test in it; names the command, the
/// namespace and the test.
#[derive(Debug, thiserror::Error)]
pub enum NetnsError {
    #[error("cannot run 'ip {command}': {source} (needs iproute2 and root)")]
    IpNotRun {
        command: String,
        #[source]
        source: std::io::Error,
    },
    #[error("'ip {command}' failed: {stderr}")]
    IpFailed { command: String, stderr: String },
    /// The child's output does not show exactly one passed test named `test`.
    #[error("{0}")]
    NotOneTest(String),
    #[error("test {test} inside namespace {namespace}: {source}")]
    Child {
        test: String,
        namespace: String,
        #[source]
        source: Box<NetnsError>,
    },
    #[error("test {test} failed inside namespace {namespace} ({status})")]
    ChildFailed {
        test: String,
        namespace: String,
        status: std::process::ExitStatus,
    },
    /// Starting, reading or waiting for the child process (`what` says which).
    #[error("{what}: {source}")]
    Process {
        what: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{INSIDE} is set but this namespace has interfaces other than lo")]
    NotLoopbackOnly,
}

fn process(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> NetnsError {
    let what = what.into();
    move |source| NetnsError::Process { what, source }
}

fn ip(args: &[&str]) -> Result<(), NetnsError> {
    let command = args.join(" ");
    let out = Command::new("ip")
        .args(args)
        .output()
        .map_err(|source| NetnsError::IpNotRun {
            command: command.clone(),
            source,
        })?;
    if out.status.success() {
        Ok(())
    } else {
        Err(NetnsError::IpFailed {
            command,
            stderr: String::from_utf8_lossy(&out.stderr).trim().to_string(),
        })
    }
}

/// Creates namespace `ns` with only loopback (lo up, multicast on, 224.0.0.0/4 routed to lo), then
/// runs each of `extra_setup` (full `ip` argv, e.g. a veth pair) inside it.
fn setup_namespace(ns: &str, extra_setup: &[&[&str]]) -> Result<(), NetnsError> {
    ip(&["netns", "add", ns])?;
    ip(&["netns", "exec", ns, "ip", "link", "set", "lo", "up"])?;
    ip(&[
        "netns",
        "exec",
        ns,
        "ip",
        "link",
        "set",
        "lo",
        "multicast",
        "on",
    ])?;
    ip(&[
        "netns",
        "exec",
        ns,
        "ip",
        "route",
        "add",
        "224.0.0.0/4",
        "dev",
        "lo",
    ])?;
    for cmd in extra_setup {
        let mut full = vec!["netns", "exec", ns];
        full.extend_from_slice(cmd);
        ip(&full)?;
    }
    Ok(())
}

/// True when the only network interface is `lo`.
pub fn in_loopback_namespace() -> bool {
    std::fs::read_dir("/sys/class/net")
        .map(|d| d.filter_map(|e| e.ok()).all(|e| e.file_name() == "lo"))
        .unwrap_or(false)
}

/// Checks a libtest run of `--exact test_name`: exactly one test ran, it is `test_name`, and it
/// passed. `stdout` is the child's whole standard output (the test's own prints may be mixed in).
pub fn check_single_test_passed(stdout: &str, test_name: &str) -> Result<(), NetnsError> {
    let lines: Vec<&str> = stdout.lines().map(str::trim_end).collect();
    let running: Vec<&&str> = lines.iter().filter(|l| l.starts_with("running ")).collect();
    if running.len() != 1 || *running[0] != "running 1 test" {
        return Err(NetnsError::NotOneTest(format!(
            "expected libtest to run exactly 1 test named '{test_name}', it reported {:?} (a renamed test or a typo in the name?)",
            running
        )));
    }
    // with --nocapture the test's own prints may follow "test NAME ... " on the same line and
    // push the "ok" further down, so the name is checked here and the verdict in the summary
    let started = format!("test {test_name} ... ");
    if !lines.iter().any(|l| l.starts_with(&started)) {
        return Err(NetnsError::NotOneTest(format!(
            "no line starting with '{started}' in the child's output: another test ran"
        )));
    }
    let summary: Vec<&&str> = lines
        .iter()
        .filter(|l| l.starts_with("test result: "))
        .collect();
    match summary.as_slice() {
        [s] if s.starts_with("test result: ok. 1 passed; 0 failed; 0 ignored;") => Ok(()),
        other => Err(NetnsError::NotOneTest(format!(
            "expected 'test result: ok. 1 passed; 0 failed; 0 ignored; …', got {other:?}"
        ))),
    }
}

/// Returns `true` inside a loopback-only namespace (run the test body), `false` after having run
/// the test in a fresh one and checked that exactly this test ran there and passed (panics
/// otherwise).
pub fn isolate(test_name: &str) -> bool {
    isolate_with(test_name, &[])
}

/// [`isolate`] with `extra_setup`: commands (full `ip` argv) run inside the new namespace before
/// the test, e.g. to add a veth pair. Without extra setup, a process that already runs in a
/// loopback-only namespace (e.g. under `scripts/netns_run.sh`) runs the body directly.
pub fn isolate_with(test_name: &str, extra_setup: &[&[&str]]) -> bool {
    if std::env::var_os(INSIDE).is_some() {
        // a namespace made with extra setup has the interfaces the test asked for (e.g. a veth
        // pair that must stay silent); one made without must hold nothing but lo
        assert!(
            !extra_setup.is_empty() || in_loopback_namespace(),
            "{INSIDE} is set but this namespace has interfaces other than lo"
        );
        std::env::set_var("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST");
        return true;
    }
    if extra_setup.is_empty() && in_loopback_namespace() {
        std::env::set_var("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST");
        return true;
    }
    let short: String = test_name
        .chars()
        .filter(|c| c.is_ascii_alphanumeric())
        .take(12)
        .collect();
    // unique per call: tests of one binary run in parallel and may share a name prefix
    static NEXT: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let ns = format!("ls-{}-{n}-{short}", std::process::id());
    let result = setup_namespace(&ns, extra_setup).and_then(|()| run_child(&ns, test_name));
    let _ = ip(&["netns", "del", &ns]);
    if let Err(e) = result {
        panic!("{e}");
    }
    false
}

/// Runs `--exact test_name` of this test binary in `ns`, echoing its output as it comes, and
/// checks it.
fn run_child(ns: &str, test_name: &str) -> Result<(), NetnsError> {
    let exe = std::env::current_exe().map_err(process("test binary path"))?;
    let mut child = Command::new("ip")
        .args(["netns", "exec", ns])
        .arg(exe)
        .args([
            "--exact",
            test_name,
            "--include-ignored",
            "--nocapture",
            "--test-threads",
            "1",
        ])
        .env(INSIDE, "1")
        .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        .stdout(Stdio::piped())
        .spawn()
        .map_err(process(format!("cannot run the test in namespace {ns}")))?;
    let mut stdout = String::new();
    if let Some(out) = child.stdout.take() {
        for line in BufReader::new(out).lines() {
            let line = line.map_err(process("reading the child's output"))?;
            println!("{line}");
            stdout.push_str(&line);
            stdout.push('\n');
        }
    }
    let status = child.wait().map_err(process("waiting for the child"))?;
    if !status.success() {
        return Err(NetnsError::ChildFailed {
            test: test_name.to_string(),
            namespace: ns.to_string(),
            status,
        });
    }
    check_single_test_passed(&stdout, test_name).map_err(|e| NetnsError::Child {
        test: test_name.to_string(),
        namespace: ns.to_string(),
        source: Box::new(e),
    })
}

/// Where [`isolate_process`] left the caller.
#[derive(Debug)]
pub enum Isolation {
    /// This process runs inside a loopback-only namespace: do the work here.
    Inside,
    /// The same program, with the same arguments, ran to completion in a fresh namespace (now
    /// deleted); this is its exit status.
    RanInChild(std::process::ExitStatus),
}

/// [`isolate`] for a whole program (a benchmark or tool binary): outside a loopback-only namespace
/// it creates one, re-runs the current executable with the same arguments inside it (with
/// `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`), deletes the namespace and returns the child's exit
/// status; inside one (marked by the harness) it returns [`Isolation::Inside`]. Child processes the
/// program starts inherit the namespace.
pub fn isolate_process(label: &str) -> Result<Isolation, NetnsError> {
    if std::env::var_os(INSIDE).is_some() {
        if !in_loopback_namespace() {
            return Err(NetnsError::NotLoopbackOnly);
        }
        std::env::set_var("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST");
        return Ok(Isolation::Inside);
    }
    let short: String = label
        .chars()
        .filter(|c| c.is_ascii_alphanumeric())
        .take(12)
        .collect();
    let ns = format!("lp-{}-{short}", std::process::id());
    let result = setup_namespace(&ns, &[]).and_then(|()| {
        let exe = std::env::current_exe().map_err(process("program path"))?;
        Command::new("ip")
            .args(["netns", "exec", &ns])
            .arg(exe)
            .args(std::env::args_os().skip(1))
            .env(INSIDE, "1")
            .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
            .status()
            .map_err(process(format!("cannot run the program in namespace {ns}")))
    });
    let _ = ip(&["netns", "del", &ns]);
    result.map(Isolation::RanInChild)
}

#[cfg(test)]
mod tests {
    use super::*;

    const ONE_PASSED: &str = "\nrunning 1 test\nsome print of the test\ntest a::b ... ok\n\ntest result: ok. 1 passed; 0 failed; 0 ignored; 0 measured; 7 filtered out; finished in 1.20s\n\n";

    #[test]
    fn exactly_one_passed_test_is_accepted() {
        check_single_test_passed(ONE_PASSED, "a::b").unwrap();
    }

    #[test]
    fn zero_tests_an_ignored_test_another_name_or_two_tests_are_refused() {
        let zero = "\nrunning 0 tests\n\ntest result: ok. 0 passed; 0 failed; 0 ignored; 0 measured; 8 filtered out; finished in 0.00s\n";
        let e = check_single_test_passed(zero, "a::b")
            .unwrap_err()
            .to_string();
        assert!(e.contains("typo"), "{e}");
        let ignored = "\nrunning 1 test\ntest a::b ... ignored\n\ntest result: ok. 0 passed; 0 failed; 1 ignored; 0 measured; 7 filtered out; finished in 0.00s\n";
        assert!(check_single_test_passed(ignored, "a::b").is_err());
        assert!(check_single_test_passed(ONE_PASSED, "a::c").is_err());
        let two = "\nrunning 2 tests\ntest a::b ... ok\ntest a::bb ... ok\n\ntest result: ok. 2 passed; 0 failed; 0 ignored; 0 measured; 6 filtered out; finished in 0.00s\n";
        assert!(check_single_test_passed(two, "a::b").is_err());
        assert!(check_single_test_passed("", "a::b").is_err());
    }
}
