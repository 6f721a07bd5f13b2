//! Fault injection on the real node processes (loopback-only namespaces): a crashed controller, a
//! stopped position loop, an e-stop during a chirp, and fuzzed messages and parameter sets. The safe
//! state is u = 0 V applied by the plant's input stage (docs/decisions/0007-safe-state.md). Each
//! test prints its measured figure.

use limbact_msgs::rcl_interfaces::{parameter_type, Parameter, ParameterValue};
use limbact_msgs::sensor_msgs::JointState;
use limbact_msgs::std_msgs::Bool;
use limbact_node::TimeMode;
use limbact_tests::graph::params_file;
use limbact_tests::observers::{ObserverSpec, Observers};
use limbact_tests::probe::{DiagnosticsReader, Reference};
use limbact_tests::{isolate, Graph, Probe};
use std::time::Duration;

/// Realtime tests judge wall-clock behaviour: run them one at a time.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

const TIMEOUT_S: f64 = 0.05;
const PERIOD_NS: u64 = 1_000_000;

fn plant_args<'a>(
    ns: &'a str,
    time_mode: &'a str,
    mechanics: &'a str,
    load: &'a str,
) -> Vec<String> {
    [
        "--params-file".to_string(),
        params_file("plant_sim.yaml"),
        "-r".into(),
        format!("__ns:={ns}"),
        "-p".into(),
        format!("time_mode:={time_mode}"),
        "-p".into(),
        format!("mechanics:={mechanics}"),
        "-p".into(),
        format!("load:={load}"),
        "-p".into(),
        format!("safety.command_timeout_s:={TIMEOUT_S}"),
    ]
    .to_vec()
}

fn controller_args(file: &str, ns: &str, time_mode: &str, mode: &str) -> Vec<String> {
    vec![
        "--params-file".into(),
        params_file(file),
        "-r".into(),
        format!("__ns:={ns}"),
        "-p".into(),
        format!("time_mode:={time_mode}"),
        "-p".into(),
        format!("mode:={mode}"),
        "-p".into(),
        format!("safety.command_timeout_s:={TIMEOUT_S}"),
    ]
}

fn start(graph: &mut Graph, exe: &str, args: &[String]) {
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    graph.start(exe, &refs);
}

fn torque(nm: f64) -> Option<Reference> {
    Some(Reference::Torque {
        torque_nm: nm,
        rate_nm_s: 0.0,
    })
}

/// A reference that starts at the measured torque (for long enough that a controller that is still
/// discovering its peers arms on it) and then asks for `nm`.
fn ramp_in(nm: f64) -> impl FnMut(f64, &JointState) -> Option<Reference> {
    move |t, js| torque(if t < 0.3 { js.effort[1] } else { nm })
}

/// Follows with `reference` until the controllers answer (discovery done both ways), at most 15 s.
fn warm_up(probe: &mut Probe, mut reference: impl FnMut(f64, &JointState) -> Option<Reference>) {
    for _ in 0..150 {
        let (_, commands) = probe.follow(Duration::from_millis(100), &mut reference);
        if !commands.is_empty() {
            return;
        }
    }
    panic!("the controllers never answered");
}

/// The realtime SEHA torque loop on a blocked load in `ns` (plant_sim + torque_controller
/// `seha_pi`), a probe and a diagnostics reader, warmed up until the controller answers.
fn realtime_seha_loop(label: &str, ns: &str) -> (Graph, Probe, DiagnosticsReader) {
    let mut graph = Graph::new(label);
    start(
        &mut graph,
        "plant_sim",
        &plant_args(ns, "realtime", "seha", "blocked"),
    );
    start(
        &mut graph,
        "torque_controller",
        &controller_args("torque_controller.yaml", ns, "realtime", "seha_pi"),
    );
    let mut probe = Probe::new(ns, TimeMode::Realtime);
    let diag = DiagnosticsReader::new(&mut probe);
    probe.wait_for_plant(Duration::from_secs(30));
    warm_up(&mut probe, |_, js| torque(js.effort[1]));
    (graph, probe, diag)
}

#[test]
fn a_killed_torque_controller_leaves_the_plant_in_the_safe_state_until_reset() {
    let _serial = serial();
    if !isolate("a_killed_torque_controller_leaves_the_plant_in_the_safe_state_until_reset") {
        return;
    }
    let ns = "/t";
    let (mut graph, mut probe, diag) = realtime_seha_loop("kill", ns);
    let (seen, before) = probe.follow(Duration::from_millis(800), ramp_in(10.0));
    assert!(
        seen.iter().rev().take(100).any(|s| s.applied_u_v != 0.0),
        "the loop never ran\n{}",
        graph.logs()
    );

    graph.kill(1);
    let (seen, commands) = probe.follow(Duration::from_millis(400), |_, _| torque(10.0));
    let last_command_ns = before
        .iter()
        .chain(&commands)
        .map(|c| c.0)
        .max()
        .expect("commands seen");
    // the safe state holds from the sample after the last non-zero one
    let last_moving = seen.iter().rposition(|s| s.applied_u_v != 0.0);
    let first_safe = &seen[last_moving.map_or(0, |i| i + 1).min(seen.len() - 1)];
    assert_eq!(first_safe.applied_u_v, 0.0, "never reached the safe state");
    let time_to_safe_s = first_safe.stamp_ns.saturating_sub(last_command_ns) as f64 * 1e-9;
    eprintln!("FIGURE kill torque controller: safe state {:.1} ms after its last command (timeout {} ms, period 1 ms)", time_to_safe_s * 1e3, TIMEOUT_S * 1e3);
    // timeout + one period, plus scheduling slack of this shared 2-core machine (the figure is printed)
    assert!(
        time_to_safe_s <= TIMEOUT_S + PERIOD_NS as f64 * 1e-9 + 0.010,
        "safe state after {time_to_safe_s} s"
    );
    let d = diag.wait_for("plant_sim: actuator", Duration::from_secs(5), |kv| {
        kv["last_fault"].contains("command timeout")
    });
    assert_eq!(d["lifecycle_state"], "inactive");

    // restarted: its commands arrive, but nothing moves until reset and a fresh reference
    start(
        &mut graph,
        "torque_controller",
        &controller_args("torque_controller.yaml", ns, "realtime", "seha_pi"),
    );
    warm_up(&mut probe, |_, js| torque(js.effort[1]));
    // (a reference 2 N·m above the measured torque: the PI asks for a command)
    let (seen, commands) = probe.follow(Duration::from_millis(800), |_, js| {
        torque(js.effort[1] + 2.0)
    });
    assert!(
        commands.iter().any(|c| c.1 != 0.0),
        "the restarted controller sends commands: {} seen, last {:?}; spring torque {:?}\n{}",
        commands.len(),
        commands.last(),
        seen.last().map(|s| s.hydraulic.spring_torque_nm),
        graph.logs()
    );
    assert!(
        seen.iter().all(|s| s.applied_u_v == 0.0),
        "moved before a reset"
    );
    // the controller first, then the actuator (decision 0007): an armed controller's answer to
    // the first state after the plant re-arms would otherwise be applied
    for node in ["/t/torque_controller", "/t/plant_sim"] {
        let r = probe.reset(node);
        assert!(r.success, "{node}: {}", r.message);
    }
    // an old far setpoint (30 N·m while the spring is relaxed) does not re-arm the controller...
    let (seen, _) = probe.follow(Duration::from_millis(300), |_, _| torque(30.0));
    assert!(
        seen.iter().all(|s| s.applied_u_v == 0.0),
        "jumped to an old setpoint"
    );
    // ...a fresh reference at the current state does
    let (seen, _) = probe.follow(Duration::from_millis(600), ramp_in(10.0));
    assert!(
        seen.iter().any(|s| s.applied_u_v != 0.0),
        "did not re-arm after reset and a fresh reference\n{}",
        graph.logs()
    );
}

#[test]
fn stopping_the_position_controller_stops_the_torque_loop() {
    let _serial = serial();
    if !isolate("stopping_the_position_controller_stops_the_torque_loop") {
        return;
    }
    let ns = "/t";
    let mut graph = Graph::new("cascade");
    start(
        &mut graph,
        "plant_sim",
        &plant_args(ns, "realtime", "rigid", "free"),
    );
    start(
        &mut graph,
        "torque_controller",
        &controller_args("torque_controller.yaml", ns, "realtime", "mb"),
    );
    start(
        &mut graph,
        "position_controller",
        &controller_args("position_controller.yaml", ns, "realtime", "mb_cascade"),
    );
    let mut probe = Probe::new(ns, TimeMode::Realtime);
    probe.wait_for_plant(Duration::from_secs(30));
    warm_up(&mut probe, |_, _| {
        Some(Reference::Position { position_rad: 0.0 })
    });
    let step = |t: f64, _: &JointState| {
        Some(Reference::Position {
            position_rad: if t < 0.3 { 0.0 } else { 0.05 },
        })
    };
    let (seen, _) = probe.follow(Duration::from_millis(800), step);
    assert!(
        seen.iter().any(|s| s.applied_u_v != 0.0),
        "cascade never ran\n{}",
        graph.logs()
    );
    graph.kill(2);
    let (seen, commands) = probe.follow(Duration::from_millis(400), step);
    // the torque controller holds its safe output (0 V) once the torque reference is stale
    let last_nonzero = commands
        .iter()
        .filter(|c| c.1 != 0.0)
        .map(|c| c.0)
        .max()
        .unwrap_or(0);
    let after: Vec<_> = commands.iter().filter(|c| c.0 > last_nonzero).collect();
    assert!(
        !after.is_empty() && after.iter().all(|c| c.1 == 0.0),
        "the torque loop kept following the last reference"
    );
    let tail: Vec<_> = seen.iter().rev().take(100).collect();
    assert!(
        tail.iter().all(|s| s.applied_u_v == 0.0),
        "the plant still applies a command"
    );
    eprintln!("FIGURE stop position controller: torque loop at 0 V from the last non-zero command at {:.3} s", last_nonzero as f64 * 1e-9);
}

#[test]
fn an_e_stop_during_a_50_nm_chirp_is_applied_within_a_period_and_stays_latched() {
    let _serial = serial();
    if !isolate("an_e_stop_during_a_50_nm_chirp_is_applied_within_a_period_and_stays_latched") {
        return;
    }
    let ns = "/t";
    let mut graph = Graph::new("estop");
    start(
        &mut graph,
        "plant_sim",
        &plant_args(ns, "lockstep", "rigid", "blocked"),
    );
    start(
        &mut graph,
        "torque_controller",
        &controller_args("torque_controller.yaml", ns, "lockstep", "mb"),
    );
    let mut probe = Probe::new(ns, TimeMode::Lockstep);
    probe.wait_for_plant(Duration::from_secs(30));
    let chirp = limbact_experiments::reference::LinearChirp {
        amplitude: 50.0,
        start_frequency_hz: 1.0,
        end_frequency_hz: 10.0,
        duration_s: 10.0,
    };
    let reference = move |k: usize| {
        let t = k as f64 * 1e-3;
        Reference::Torque {
            torque_nm: chirp.value(t),
            rate_nm_s: chirp.rate(t),
        }
    };
    let before = probe.drive(400, reference, Duration::from_secs(120));
    assert!(before
        .hydraulic
        .iter()
        .any(|h| h.valve_command_v.abs() > 0.1));
    let estop = probe.estop_publisher();
    estop.publish(Bool { data: true }).expect("estop");
    std::thread::sleep(Duration::from_millis(100));
    let after = probe.drive(200, move |k| reference(k + 400), Duration::from_secs(120));
    // hydraulic_state of period k shows what was applied over period k − 1
    let first_safe = after
        .hydraulic
        .iter()
        .position(|h| h.valve_command_v == 0.0)
        .expect("never safe");
    eprintln!("FIGURE e-stop during the 50 N·m chirp: safe state applied from the {}th period after the e-stop was seen", first_safe);
    assert!(
        first_safe <= 2,
        "safe state only after {first_safe} periods"
    );
    assert!(after.hydraulic[first_safe..]
        .iter()
        .all(|h| h.valve_command_v == 0.0));
    // latched across a controller restart
    graph.kill(1);
    start(
        &mut graph,
        "torque_controller",
        &controller_args("torque_controller.yaml", ns, "lockstep", "mb"),
    );
    let again = probe.drive(200, move |k| reference(k + 600), Duration::from_secs(120));
    assert!(
        again.hydraulic.iter().all(|h| h.valve_command_v == 0.0),
        "the e-stop did not stay latched"
    );
    assert!(
        !probe.reset("/t/plant_sim").success,
        "reset must be refused while the e-stop is pressed"
    );
}

fn double(name: &str, x: f64) -> Parameter {
    Parameter {
        name: name.into(),
        value: ParameterValue {
            type_: parameter_type::DOUBLE,
            double_value: x,
            ..Default::default()
        },
    }
}
fn string(name: &str, s: &str) -> Parameter {
    Parameter {
        name: name.into(),
        value: ParameterValue {
            type_: parameter_type::STRING,
            string_value: s.into(),
            ..Default::default()
        },
    }
}

#[test]
fn a_thousand_bad_messages_and_a_thousand_bad_parameter_sets_change_nothing() {
    let _serial = serial();
    if !isolate("a_thousand_bad_messages_and_a_thousand_bad_parameter_sets_change_nothing") {
        return;
    }
    let ns = "/t";
    let mut graph = Graph::new("fuzz");
    start(
        &mut graph,
        "plant_sim",
        &plant_args(ns, "lockstep", "seha", "blocked"),
    );
    start(
        &mut graph,
        "torque_controller",
        &controller_args("torque_controller.yaml", ns, "lockstep", "seha_pi"),
    );
    let mut probe = Probe::new(ns, TimeMode::Lockstep);
    let diag = DiagnosticsReader::new(&mut probe);
    probe.wait_for_plant(Duration::from_secs(30));
    let valve = probe.valve_publisher();
    std::thread::sleep(Duration::from_millis(500)); // let the plant match our publisher

    // 1000 bad commands: not finite, out of range, from the future, stale
    let mut sent = 0u64;
    let mut rng = 0x2545_F491_4F6C_DD1Du64;
    let mut next = || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        rng
    };
    while sent < 1000 {
        let stamp = probe.latest_stamp(Duration::from_secs(10));
        let now_ns = stamp.sec as u64 * 1_000_000_000 + stamp.nanosec as u64;
        for _ in 0..20 {
            let (u, stamp_ns) = match next() % 6 {
                0 => (f64::NAN, now_ns),
                1 => (f64::INFINITY, now_ns),
                2 => (f64::NEG_INFINITY, now_ns),
                3 => (10.0 + 1.0 + (next() % 1000) as f64, now_ns),
                4 => (1.0, now_ns + 1_000_000_000 + next() % 1_000_000_000),
                _ => (-11.0 - (next() % 100) as f64 * 0.5, now_ns),
            };
            let header = limbact_msgs::std_msgs::Header::new(
                limbact_node::stamps::time_from_ns(stamp_ns),
                "",
            );
            valve
                .publish(limbact_msgs::limbact_interfaces::ValveCommand { header, u_v: u })
                .expect("publish");
            sent += 1;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let d = diag.wait_for("plant_sim: actuator", Duration::from_secs(10), |kv| {
        kv["dropped_commands"].parse::<u64>().unwrap_or(0) >= 1000
    });
    eprintln!("FIGURE fuzz: {sent} bad valve commands sent, plant counted {} dropped ({} not finite, {} out of range, {} future)", d["dropped_commands"], d["dropped_not_finite"], d["dropped_out_of_range"], d["dropped_future"]);
    assert_eq!(d["dropped_commands"], "1000");
    assert!(
        probe
            .hydraulic_states()
            .iter()
            .all(|h| h.valve_command_v == 0.0),
        "a bad command was applied"
    );

    // 1000 bad parameter sets: NaN, negative, wrong type, unknown names, inconsistent, read-only
    let sets: Vec<Vec<Parameter>> = (0..1000)
        .map(|i| match i % 8 {
            0 => vec![double("seha_pi.p", f64::NAN)],
            1 => vec![double("seha_pi.i", -1.0 - i as f64)],
            2 => vec![string("seha_pi.p", "fast")],
            3 => vec![double(&format!("no_such_gain_{i}"), 1.0)],
            4 => vec![
                double("seha_pi.u_clamp_min", 5.0),
                double("seha_pi.u_clamp_max", 1.0),
            ],
            5 => vec![double("period_s", 0.002)],
            6 => vec![string("mode", "fast")],
            _ => vec![
                double("seha_pi.p", 0.7),
                double("mb.pressure_pi.p", f64::INFINITY),
            ],
        })
        .collect();
    let results = probe.set_many("/t/torque_controller", sets);
    let refused = results.iter().filter(|r| !r.successful).count();
    let accepted = results.iter().filter(|r| r.successful).count();
    eprintln!(
        "FIGURE fuzz: 1000 bad parameter sets, {} results, {refused} refused, {accepted} accepted",
        results.len()
    );
    assert_eq!(accepted, 0, "a bad parameter set was accepted");
    assert!(
        results.iter().all(|r| !r.reason.is_empty()),
        "a refusal without a reason"
    );
    // nothing changed: the gains in use are still the file's
    let good = probe.set_many("/t/torque_controller", vec![vec![double("seha_pi.d", 0.0)]]);
    assert!(
        good[0].successful,
        "the node no longer takes a valid set: {}",
        good[0].reason
    );
    graph.check_alive().expect("nodes stayed up");
    let rec = probe.drive(
        20,
        |_| Reference::Torque {
            torque_nm: 0.0,
            rate_nm_s: 0.0,
        },
        Duration::from_secs(60),
    );
    assert_eq!(rec.valve_v.len(), 20, "the loop still runs");
    let states = probe.torque_states();
    let s = states.iter().rev().find(|s| s.error.abs() > 1e-9);
    if let Some(s) = s {
        assert!(
            (s.p_term / s.error - 0.5).abs() < 1e-12,
            "seha_pi.p changed"
        );
    }
}

#[test]
fn a_cut_link_between_plant_and_controllers_leaves_the_plant_safe_until_reset() {
    let _serial = serial();
    let plant = plant_args("/t", "realtime", "seha", "blocked");
    if !limbact_tests::link::with_plant_across_a_link(
        "a_cut_link_between_plant_and_controllers_leaves_the_plant_safe_until_reset",
        &plant,
    ) {
        return;
    }
    // here: the controllers' namespace; the plant runs across the veth link
    let mut graph = Graph::new("link");
    start(
        &mut graph,
        "torque_controller",
        &controller_args("torque_controller.yaml", "/t", "realtime", "seha_pi"),
    );
    let mut probe = Probe::with_range(
        "/t",
        TimeMode::Realtime,
        limbact_ros::env::DiscoveryRange::Subnet,
    );
    let diag = DiagnosticsReader::new(&mut probe);
    probe.wait_for_plant(Duration::from_secs(30));
    warm_up(&mut probe, |_, js| torque(js.effort[1]));
    let (seen, _) = probe.follow(Duration::from_millis(800), ramp_in(10.0));
    assert!(
        seen.iter().rev().take(100).any(|s| s.applied_u_v != 0.0),
        "the loop never ran across the link\n{}",
        graph.logs()
    );

    limbact_tests::link::set_link(false);
    std::thread::sleep(Duration::from_millis(500));
    limbact_tests::link::set_link(true);
    // back: the plant answers again, still in the safe state, with the timeout latched
    let d = diag.wait_for("plant_sim: actuator", Duration::from_secs(30), |kv| {
        kv["last_fault"].contains("command timeout")
    });
    assert_eq!(d["lifecycle_state"], "inactive");
    let (seen, commands) = probe.follow(Duration::from_millis(600), |_, js| {
        torque(js.effort[1] + 2.0)
    });
    assert!(
        !seen.is_empty() && !commands.is_empty(),
        "no traffic after the link came back"
    );
    assert!(
        seen.iter().all(|s| s.applied_u_v == 0.0),
        "moved before a reset"
    );
    eprintln!(
        "FIGURE cut link: plant latched '{}' and stayed safe after the link came back",
        d["last_fault"]
    );
    // the controller first, then the actuator (decision 0007): an armed controller's answer to
    // the first state after the plant re-arms would otherwise be applied
    for node in ["/t/torque_controller", "/t/plant_sim"] {
        let r = probe.reset(node);
        assert!(r.success, "{node}: {}", r.message);
    }
    warm_up(&mut probe, |_, js| torque(js.effort[1]));
    let (seen, _) = probe.follow(Duration::from_millis(600), ramp_in(10.0));
    assert!(
        seen.iter().any(|s| s.applied_u_v != 0.0),
        "did not re-arm after reset and a fresh reference"
    );
}

/// `n` observer processes' worth of subscribers (the benchmark's observers role), started once
/// they have taken `/diagnostics` (so discovery with the graph is done) and, when `streaming`,
/// `joint_states` too.
fn observers(ns: &str, n: usize, insist_reliable: bool, streaming: bool) -> Observers {
    let exe = limbact_tests::graph::bin_dir()
        .join("examples")
        .join("graph_bench");
    assert!(
        exe.exists(),
        "{} not built (scripts/test.sh builds the examples)",
        exe.display()
    );
    let spec = ObserverSpec {
        participants: n,
        readers: 1,
        insist_reliable,
    };
    let mut o = Observers::start(&exe, ns, spec).expect("observers");
    o.wait_until(Duration::from_secs(30), |o| {
        o.taken_of("/diagnostics") >= n as u64 && (!streaming || o.taken_of("joint_states") > 0)
    })
    .expect("observers took nothing");
    o
}

/// Decision 0008: a `ros2 topic echo` suspended with Ctrl-Z (or a recorder that insists on reliable
/// and then hangs) must not stall the 1 kHz loop. Observers of both kinds suspended for 11.5 s: the
/// plant keeps running its periods, no publish fails, no fault is latched, the loop keeps answering.
#[test]
fn suspended_observers_do_not_stall_the_realtime_loop() {
    let _serial = serial();
    if !isolate("suspended_observers_do_not_stall_the_realtime_loop") {
        return;
    }
    let ns = "/t";
    let (graph, mut probe, diag) = realtime_seha_loop("observers", ns);
    // the adapted ones receive the streams; the insisting ones only what is offered reliable
    let adapted = observers(ns, 3, false, true);
    let insisting = observers(ns, 3, true, false);
    // let them match and take samples, then suspend them all
    let (seen, _) = probe.follow(Duration::from_millis(500), ramp_in(10.0));
    assert!(
        seen.iter().any(|s| s.applied_u_v != 0.0),
        "the loop never ran\n{}",
        graph.logs()
    );
    for o in [&adapted, &insisting] {
        o.signal("-STOP").expect("suspend the observers");
    }
    // longer than a reliable writer's send window in rustdds 0.15 (8192 unacknowledged samples,
    // 8.2 s at 1 kHz): a reliable stream would block from here on
    let _ = probe.follow(Duration::from_secs(9), |_, _| torque(10.0));
    let before = diag.wait_for("plant_sim: actuator", Duration::from_secs(5), |_| true);
    let t0 = std::time::Instant::now();
    let (seen, commands) = probe.follow(Duration::from_millis(2500), |_, _| torque(10.0));
    let after = diag.wait_for("plant_sim: actuator", Duration::from_secs(5), |kv| {
        kv["periods"].parse::<u64>().unwrap_or(0)
            > before["periods"].parse::<u64>().unwrap_or(u64::MAX) + 1000
    });
    let wall_s = t0.elapsed().as_secs_f64();
    let periods = after["periods"].parse::<u64>().unwrap_or(0)
        - before["periods"].parse::<u64>().unwrap_or(0);
    drop((adapted, insisting)); // killed, suspended or not
    eprintln!(
        "FIGURE suspended observers (3 adapted + 3 insisting on reliable), 9 s after suspending them: the plant ran {periods} periods in {wall_s:.2} s; publish errors {}; last fault '{}'",
        after["publish_errors"], after["last_fault"]
    );
    // a stalled loop would run a few periods per 100 ms write timeout: half the wall-clock periods
    // is far from both (this is not a latency figure; that is benchmark part 5)
    assert!(
        periods as f64 >= 0.5 * wall_s * 1e3,
        "the plant stalled: {periods} periods in {wall_s} s"
    );
    assert_eq!(after["publish_errors"], "0", "a publish failed: {after:?}");
    assert_eq!(after["last_fault"], "", "a fault latched: {after:?}");
    assert_eq!(after["lifecycle_state"], "active");
    assert!(
        commands.len() as f64 >= 0.5 * seen.len() as f64 && commands.iter().any(|c| c.1 != 0.0),
        "the controller stopped answering: {} commands for {} states",
        commands.len(),
        seen.len()
    );
}
