//! DDS Security with SROS2 enclaves (issue 27, decision 0022), on the real node processes inside
//! loopback-only namespaces: the `ROS_SECURITY_*` rules, refused enclaves named, the secured
//! realtime and lockstep loops, an intruder whose valve commands never reach the plant, and Debian's
//! Cyclone DDS as an independent peer.

use limbact_msgs::limbact_interfaces::ValveCommand;
use limbact_msgs::rcl_interfaces::Log;
use limbact_msgs::std_msgs::Header;
use limbact_node::TimeMode;
use limbact_ros::args::RosArgs;
use limbact_ros::env::{DdsEnv, DiscoveryRange};
use limbact_ros::qos::TopicQos;
use limbact_ros::security::SecurityEnv;
use limbact_ros::spec::ParamSpecSet;
use limbact_ros::RosNode;
use limbact_tests::graph::params_file;
use limbact_tests::probe::{DiagnosticsReader, Reference};
use limbact_tests::security::{run_to_end, CyclonePeer, Keystore};
use limbact_tests::{isolate, Graph, Probe};
use std::path::Path;
use std::time::{Duration, Instant};

static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());
fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

const NS: &str = "/elbow";

fn plant_args(time_mode: &str, enclave: Option<&str>) -> Vec<String> {
    let mut a = vec![
        "--params-file".to_string(),
        params_file("plant_sim.yaml"),
        "-r".into(),
        format!("__ns:={NS}"),
        "-p".into(),
        format!("time_mode:={time_mode}"),
        "-p".into(),
        "mechanics:=seha".into(),
        "-p".into(),
        "load:=blocked".into(),
    ];
    if let Some(e) = enclave {
        a.extend(["--enclave".to_string(), e.to_string()]);
    }
    a
}

fn refs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

fn torque(nm: f64) -> Option<Reference> {
    Some(Reference::Torque {
        torque_nm: nm,
        rate_nm_s: 0.0,
    })
}

/// A node of the test process with explicit security settings.
fn test_node(name: &str, security: &SecurityEnv) -> RosNode {
    let (args, _) = RosArgs::parse(["--ros-args", "-r", &format!("__ns:={NS}")]).expect("args");
    let env = DdsEnv {
        domain_id: 0,
        discovery_range: DiscoveryRange::Localhost,
    };
    RosNode::with_security(name, "/", ParamSpecSet::new(), args, env, security).expect(name)
}

/// Enforce: every broken enclave is refused before any DDS traffic, naming the file and what is
/// wrong; the process exits with an error.
#[test]
fn enforce_refuses_a_missing_or_broken_enclave_naming_the_file() {
    let _s = serial();
    if !isolate("enforce_refuses_a_missing_or_broken_enclave_naming_the_file") {
        return;
    }
    let ks = Keystore::create("refuse");
    let other = Keystore::create("other-ca");
    // expired identity certificate
    ks.add_enclave("/elbow/expired", "plant_sim", Some("20210101000000Z"));
    // permissions signed by another CA
    let d = ks.copy_enclave("/elbow/plant_sim", "/elbow/other_ca");
    other.sign(
        &d.join("../plant_sim/permissions.xml"),
        &d.join("permissions.p7s"),
    );
    // a governance changed after it was signed: unauthenticated participants allowed
    let d = ks.copy_enclave("/elbow/plant_sim", "/elbow/tampered");
    let g = std::fs::read_to_string(d.join("governance.p7s")).expect("governance");
    assert!(g.contains("<allow_unauthenticated_participants>false"));
    std::fs::write(
        d.join("governance.p7s"),
        g.replace(
            "<allow_unauthenticated_participants>false",
            "<allow_unauthenticated_participants>true",
        ),
    )
    .expect("write");
    // a key in the traditional EC format (rustdds reads PKCS#8 only)
    let d = ks.copy_enclave("/elbow/plant_sim", "/elbow/ec_key");
    let st = std::process::Command::new("openssl")
        .args(["ec", "-in"])
        .arg(d.join("key.pem"))
        .arg("-out")
        .arg(d.join("key.pem"))
        .stderr(std::process::Stdio::null())
        .status()
        .expect("openssl");
    assert!(st.success());
    ks.export("Enforce");

    let cases = [
        ("/elbow/nobody", "enclaves/elbow/nobody", "no folder"),
        ("/elbow/expired", "expired/cert.pem", "certificate expired"),
        (
            "/elbow/other_ca",
            "other_ca/permissions.p7s",
            "not signed by the permissions CA",
        ),
        (
            "/elbow/tampered",
            "tampered/governance.p7s",
            "changed after it was signed",
        ),
        ("/elbow/ec_key", "ec_key/key.pem", "PKCS#8"),
    ];
    for (enclave, file, what) in cases {
        let (code, stderr) = run_to_end(
            "plant_sim",
            &refs(&plant_args("realtime", Some(enclave))),
            Duration::from_secs(20),
        );
        println!("{enclave}: exit {code:?}: {}", stderr.trim());
        assert!(
            code.is_some_and(|c| c != 0),
            "{enclave}: the plant must refuse to start, exit {code:?}: {stderr}"
        );
        assert!(
            stderr.contains(file) && stderr.contains(what),
            "{enclave}: the refusal must name {file} and say '{what}': {stderr}"
        );
    }
    // no keystore variable under Enforce
    std::env::remove_var("ROS_SECURITY_KEYSTORE");
    let (code, stderr) = run_to_end(
        "plant_sim",
        &refs(&plant_args("realtime", Some("/elbow/plant_sim"))),
        Duration::from_secs(20),
    );
    assert!(code.is_some_and(|c| c != 0) && stderr.contains("ROS_SECURITY_KEYSTORE is not set"));
}

/// Permissive with the enclave missing: a warning on stderr and /rosout, the node runs unsecured
/// and its /diagnostics says so.
#[test]
fn permissive_without_the_enclave_warns_and_runs_unsecured() {
    let _s = serial();
    if !isolate("permissive_without_the_enclave_warns_and_runs_unsecured") {
        return;
    }
    let ks = Keystore::create("permissive");
    ks.export("Permissive");
    let mut graph = Graph::new("sec-permissive");
    graph.start(
        "plant_sim",
        &refs(&plant_args("realtime", Some("/elbow/no_such_enclave"))),
    );
    // the test's own nodes run unsecured, as the plant does
    std::env::remove_var("ROS_SECURITY_ENABLE");
    let mut watcher = test_node("rosout_watcher", &SecurityEnv::off());
    let rosout = watcher
        .subscription::<Log>("/rosout", TopicQos::Rosout)
        .expect("rosout");
    let mut probe = Probe::new(NS, TimeMode::Realtime);
    let diag = DiagnosticsReader::new(&mut probe);
    probe.wait_for_plant(Duration::from_secs(30));
    let kv = diag.wait_for("plant_sim: dds security", Duration::from_secs(15), |_| true);
    println!("diagnostics: {kv:?}");
    assert_eq!(kv["secured"], "false");
    assert_eq!(kv["enclave"], "/elbow/no_such_enclave");
    assert!(kv["_message"].contains("UNSECURED"));
    let start = Instant::now();
    let mut warning = None;
    while warning.is_none() && start.elapsed() < Duration::from_secs(15) {
        while let Ok(Some((log, _))) = rosout.take() {
            if log.msg.contains("running UNSECURED") {
                warning = Some(log);
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let warning = warning.expect("the warning on /rosout");
    assert_eq!(warning.level, 30, "WARN");
    graph.check_alive().expect("the plant keeps running");
    let logs = graph.logs();
    assert!(
        logs.contains("no_such_enclave") && logs.contains("running UNSECURED"),
        "the warning on stderr: {logs}"
    );
}

/// Governance `g` with a first rule that leaves `rt/*/valve_command` without write access control:
/// what a peer that skips its own permission checks would run with.
fn lax_governance(ks: &Keystore, into: &Path) {
    let xml = std::fs::read_to_string(ks.dir.join("enclaves/governance.xml")).expect("governance");
    let rule = "<topic_access_rules>\n        <topic_rule>\n          <topic_expression>rt/*/valve_command</topic_expression>\n          <enable_discovery_protection>true</enable_discovery_protection>\n          <enable_liveliness_protection>true</enable_liveliness_protection>\n          <enable_read_access_control>true</enable_read_access_control>\n          <enable_write_access_control>false</enable_write_access_control>\n          <metadata_protection_kind>NONE</metadata_protection_kind>\n          <data_protection_kind>NONE</data_protection_kind>\n        </topic_rule>";
    let lax = xml.replacen("<topic_access_rules>", rule, 1);
    let tmp = into.join("governance_lax.xml");
    std::fs::write(&tmp, lax).expect("write");
    let _ = std::fs::remove_file(into.join("governance.p7s"));
    ks.sign(&tmp, &into.join("governance.p7s"));
}

/// The realtime loop (plant_sim + torque_controller seha_pi) runs secured, each with its enclave;
/// an intruder with valid credentials whose permissions do not allow `valve_command` publishes
/// 5 V commands that never reach the plant, which counts and reports the refused writer while the
/// loop keeps running.
#[test]
fn the_realtime_loop_runs_secured_and_an_intruders_valve_commands_never_reach_the_plant() {
    let _s = serial();
    if !isolate(
        "the_realtime_loop_runs_secured_and_an_intruders_valve_commands_never_reach_the_plant",
    ) {
        return;
    }
    let ks = Keystore::create("realtime");
    ks.add_enclave("/elbow/probe", "scenario", None);
    let intruder_dir = ks.add_enclave("/intruder", "observer", None);
    lax_governance(&ks, &intruder_dir);
    ks.export("Enforce");
    let mut graph = Graph::new("sec-realtime");
    graph.start(
        "plant_sim",
        &refs(&plant_args("realtime", Some("/elbow/plant_sim"))),
    );
    let (tc_params, tc_ns) = (params_file("torque_controller.yaml"), format!("__ns:={NS}"));
    graph.start(
        "torque_controller",
        &[
            "--params-file",
            tc_params.as_str(),
            "-r",
            tc_ns.as_str(),
            "-p",
            "time_mode:=realtime",
            "-p",
            "mode:=seha_pi",
            "--enclave",
            "/elbow/torque_controller",
        ],
    );
    std::env::set_var("ROS_SECURITY_ENCLAVE_OVERRIDE", "/elbow/probe");
    let mut probe = Probe::new(NS, TimeMode::Realtime);
    let diag = DiagnosticsReader::new(&mut probe);
    probe.wait_for_plant(Duration::from_secs(60));
    let mut answered = false;
    for _ in 0..200 {
        let (_, commands) = probe.follow(Duration::from_millis(100), |_, js| torque(js.effort[1]));
        if !commands.is_empty() {
            answered = true;
            break;
        }
    }
    assert!(answered, "the secured controller never answered");
    let kv = diag.wait_for("plant_sim: dds security", Duration::from_secs(15), |_| true);
    println!("plant: {kv:?}");
    assert_eq!(kv["secured"], "true");
    assert_eq!(kv["enclave"], "/elbow/plant_sim");
    assert_eq!(kv["refused_remote_writers"], "0");

    // the intruder: a valid identity, permissions that only read
    let intruder_env = SecurityEnv {
        enclave_override: Some("/intruder".into()),
        ..SecurityEnv::from_env()
    };
    let mut intruder = test_node("intruder", &intruder_env);
    let publisher = intruder
        .publisher::<ValveCommand>("valve_command", TopicQos::RealtimePublisher)
        .expect("the intruder's own (lax) governance lets it make the writer");
    let start = Instant::now();
    let mut sent = 0;
    let mut seen = Vec::new();
    let mut commands = Vec::new();
    while start.elapsed() < Duration::from_secs(4) {
        let cmd = ValveCommand {
            header: Header {
                stamp: probe.latest_stamp(Duration::from_secs(1)),
                frame_id: String::new(),
            },
            u_v: 5.0,
        };
        if publisher.publish(cmd).is_ok() {
            sent += 1;
        }
        let (s, c) = probe.follow(Duration::from_millis(10), |_, js| torque(js.effort[1]));
        seen.extend(s);
        commands.extend(c);
    }
    let applied_5v = seen.iter().filter(|s| s.applied_u_v == 5.0).count();
    println!(
        "intruder sent {sent} commands of 5 V; the plant applied 5 V in {applied_5v} of {} periods; the controller answered {} times meanwhile",
        seen.len(),
        commands.len()
    );
    assert!(sent > 100);
    assert!(
        !seen.is_empty() && !commands.is_empty(),
        "the loop keeps running"
    );
    assert_eq!(applied_5v, 0, "an intruder's command reached the plant");
    assert!(commands.iter().all(|(_, u)| *u != 5.0));
    let kv = diag.wait_for("plant_sim: dds security", Duration::from_secs(15), |kv| {
        kv["refused_remote_writers"] != "0"
    });
    println!("plant after the intruder: {kv:?}");
    assert_eq!(kv["last_refused_topic"], "rt/elbow/valve_command");
    graph
        .check_alive()
        .expect("the loop's processes keep running");
}

fn run_quick_matrix(out: &Path, secure: bool) {
    let mut c = std::process::Command::new(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/run_experiments.sh"),
    );
    c.arg("--quick").arg("--out").arg(out);
    if secure {
        c.arg("--secure");
    }
    c.args(["--", "--only", "T-SEHA-5,P-MB-10"])
        .env("LIMBACT_BIN_DIR", limbact_tests::graph::bin_dir())
        .env_remove("ROS_SECURITY_ENABLE")
        .env_remove("ROS_SECURITY_KEYSTORE");
    let st = c.status().expect("run_experiments.sh");
    assert!(st.success(), "run_experiments.sh (secure: {secure}) failed");
}

fn without_git(summary: &Path) -> serde_json::Value {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(summary).expect("summary")).expect("json");
    if let Some(o) = v.as_object_mut() {
        o.remove("git");
    }
    v
}

/// The lockstep main job (README "Running secured") gives bit-identical results secured and
/// unsecured: every signals.csv, summary.json (but its git entry) and the printed table.
#[test]
fn the_lockstep_main_job_runs_secured_with_bit_identical_results() {
    let _s = serial();
    if !isolate("the_lockstep_main_job_runs_secured_with_bit_identical_results") {
        return;
    }
    let base = std::env::temp_dir().join(format!("limbact-sec-lockstep-{}", std::process::id()));
    let (plain, secured) = (base.join("plain"), base.join("secured"));
    run_quick_matrix(&plain, false);
    run_quick_matrix(&secured, true);
    let log = std::fs::read_to_string(secured.join("logs/limbact_container.log")).expect("log");
    assert!(
        log.contains("DDS security on: enclave /elbow/limbact_container"),
        "the secured run ran secured"
    );
    let mut compared = 0;
    for id in ["T-SEHA-5", "P-MB-10"] {
        let f = format!("runs/{id}/signals.csv");
        let a = std::fs::read(plain.join(&f)).expect("plain signals");
        let b = std::fs::read(secured.join(&f)).expect("secured signals");
        assert!(a.len() > 1000, "{f} holds the run");
        assert!(a == b, "{f} differs secured vs unsecured");
        compared += 1;
    }
    assert_eq!(
        without_git(&plain.join("summary.json")),
        without_git(&secured.join("summary.json"))
    );
    assert_eq!(
        std::fs::read_to_string(plain.join("metrics.md")).expect("metrics"),
        std::fs::read_to_string(secured.join("metrics.md")).expect("metrics")
    );
    println!("{compared} runs bit-identical secured and unsecured");
    let _ = std::fs::remove_dir_all(&base);
}

/// Debian's Cyclone DDS as an independent peer: unsecured, it reads `joint_states` from an
/// unsecured plant (the control) but discovers none of a secured plant's topics and receives
/// nothing; with the observer enclave the PKI-DH handshake with rustdds fails (rustdds 0.15.1 does
/// not accept Cyclone 0.10.2's handshake reply: `dh1 not found`, decision 0022), so it receives
/// nothing either: this test pins that gap.
#[test]
fn a_cyclone_peer_without_credentials_gets_nothing_from_the_secured_plant() {
    let _s = serial();
    if !isolate("a_cyclone_peer_without_credentials_gets_nothing_from_the_secured_plant") {
        return;
    }
    let peer = CyclonePeer::build();
    let ks = Keystore::create("cyclone");

    // control: an unsecured plant, the same peer
    std::env::remove_var("ROS_SECURITY_ENABLE");
    let mut graph = Graph::new("sec-cyclone-plain");
    graph.start("plant_sim", &refs(&plant_args("realtime", None)));
    std::thread::sleep(Duration::from_secs(1));
    let open = peer.run("read", NS, 4.0, None);
    println!("unsecured plant, peer without credentials: {}", open.line);
    assert!(
        open.received > 100,
        "the control must receive: {}",
        open.line
    );
    assert!(open.topics.contains("rt/elbow/joint_states"));
    drop(graph);

    ks.export("Enforce");
    let mut graph = Graph::new("sec-cyclone");
    graph.start(
        "plant_sim",
        &refs(&plant_args("realtime", Some("/elbow/plant_sim"))),
    );
    std::thread::sleep(Duration::from_secs(1));
    let closed = peer.run("read", NS, 4.0, None);
    println!("secured plant, peer without credentials: {}", closed.line);
    assert_eq!(closed.discovered, 0, "{}", closed.line);
    assert_eq!(closed.received, 0, "{}", closed.line);

    let observer = peer.run("read", NS, 4.0, Some(&ks.enclave_dir("/observer")));
    println!(
        "secured plant, peer with the observer enclave: {}",
        observer.line
    );
    graph.check_alive().expect("the plant keeps running");
    let logs = graph.logs();
    drop(graph);
    if observer.received > 0 {
        panic!(
            "the Cyclone observer now reads joint_states ({}): rustdds interoperates; make this the positive test and update decision 0022",
            observer.line
        );
    }
    assert!(
        logs.contains("dh1 not found"),
        "the known handshake gap should be the reason: {logs}"
    );
}

/// Counts `joint_states` a node of the test process receives in `secs`.
fn joint_states_received(node: &mut RosNode, secs: f64) -> usize {
    let sub = node
        .subscription::<limbact_msgs::sensor_msgs::JointState>(
            "joint_states",
            TopicQos::MonitorSubscription,
        )
        .expect("subscription");
    let start = Instant::now();
    let mut n = 0;
    while start.elapsed().as_secs_f64() < secs {
        while let Ok(Some(_)) = sub.take() {
            n += 1;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    n
}

/// Over the wire: a rustdds peer with the observer enclave reads the secured plant's
/// `joint_states`; a peer whose credentials come from another CA (a consistent keystore of its
/// own, so it passes its own checks) fails the handshake and receives nothing.
#[test]
fn an_observer_reads_the_secured_plant_and_a_peer_from_another_ca_is_refused() {
    let _s = serial();
    if !isolate("an_observer_reads_the_secured_plant_and_a_peer_from_another_ca_is_refused") {
        return;
    }
    let ks = Keystore::create("wire");
    let foreign = Keystore::create("wire-foreign");
    ks.export("Enforce");
    let mut graph = Graph::new("sec-wire");
    graph.start(
        "plant_sim",
        &refs(&plant_args("realtime", Some("/elbow/plant_sim"))),
    );
    let observer_env = SecurityEnv {
        enclave_override: Some("/observer".into()),
        ..SecurityEnv::from_env()
    };
    let mut observer = test_node("observer", &observer_env);
    // discovery and the handshake first, then count
    let warm = joint_states_received(&mut observer, 5.0);
    let observed = joint_states_received(&mut observer, 3.0);
    let foreign_env = SecurityEnv {
        keystore: Some(foreign.dir.clone()),
        enclave_override: Some("/observer".into()),
        ..SecurityEnv::from_env()
    };
    let mut intruder = test_node("observer", &foreign_env);
    let stolen = joint_states_received(&mut intruder, 8.0);
    println!("observer enclave: {warm} + {observed} joint_states; peer from another CA: {stolen}");
    assert!(observed > 100, "the observer reads the secured plant");
    assert_eq!(stolen, 0, "a peer from another CA must receive nothing");
    // rustdds logs the failed handshake below warning level: the plant's log does not name the peer
    graph.check_alive().expect("the plant keeps running");
}
