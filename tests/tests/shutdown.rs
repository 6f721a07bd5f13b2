//! SIGINT and SIGTERM (issue 29 item 1, decision 0019): every node of the joint, the container and
//! the driver on the emulated EtherCAT segment end through the runner's one shutdown path:
//!
//! - exit status 0, the log says why (`shutting down on SIGINT`);
//! - the lifecycle `shutdown` transition (active → finalized) on the node's `~/transition_event`;
//! - a controller's last command, seen by the probe, is its safe output (0 V, or 0 N·m from the
//!   cascade), stamped and marked as a controlled stop (`frame_id` `controlled_stop`), and nothing
//!   follows it;
//! - the plant (the driver) latches nothing for it: still active, no fault, the controlled stop
//!   counted on `/diagnostics`; a controller started again drives it with no reset (decision 0010);
//! - a second signal during the shutdown ends the process at once (status 130).
//!
//! Every DDS process runs in the test's own loopback-only namespace. Realtime, as deployed.

use limbact_node::topics::CONTROLLED_STOP_FRAME_ID;
use limbact_node::TimeMode;
use limbact_tests::ethercat::{Emulator, DRIVER_IF, VETH_SETUP};
use limbact_tests::managed::{get_state, Commands, Events};
use limbact_tests::netns::isolate_with;
use limbact_tests::probe::{DiagnosticsReader, Reference};
use limbact_tests::{isolate, Graph, Probe};
use std::time::Duration;

/// Realtime graphs: one at a time.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

const NS: &str = "/t";
const SIGNALS: [(i32, &str); 2] = [(libc::SIGINT, "SIGINT"), (libc::SIGTERM, "SIGTERM")];
const REALTIME: (&str, &str) = ("time_mode", "realtime");

/// Sends `signal` to process `index` and checks the clean end: status 0 and the reason logged.
/// The events and commands are taken while the process still runs (a reader loses the samples of
/// a participant that has left).
fn stop_cleanly(
    graph: &mut Graph,
    index: usize,
    signal: i32,
    name: &str,
    events: &mut [&mut Events],
    mut commands: Option<&mut Commands>,
) -> String {
    graph.signal(index, signal);
    let start = std::time::Instant::now();
    let status = loop {
        for e in events.iter_mut() {
            e.take();
        }
        if let Some(c) = commands.as_mut() {
            c.take();
        }
        if let Some(status) = graph.wait_exit(index, Duration::from_millis(2)) {
            break status;
        }
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "still running 10 s after {name}\n{}",
            graph.logs()
        );
    };
    let log = graph.log(index);
    assert_eq!(status.code(), Some(0), "{name}: {status}\n{log}");
    assert!(
        log.contains(&format!("shutting down on {name}")),
        "the log does not say why:\n{log}"
    );
    eprintln!(
        "--- after {name} (exit status {status}):\n{}",
        log.lines()
            .filter(|l| l.contains("shutting down")
                || l.contains("lifecycle")
                || l.contains("safe output")
                || l.contains("stopped cleanly")
                || l.contains("leaving OP"))
            .collect::<Vec<_>>()
            .join("\n")
    );
    log
}

/// A sine torque reference around 0 N·m (within the re-arm window from rest).
fn torque_sine(t: f64) -> Option<Reference> {
    let w = 2.0 * std::f64::consts::PI * 2.0;
    Some(Reference::Torque {
        torque_nm: 3.0 * (w * t).sin(),
        rate_nm_s: 3.0 * w * (w * t).cos(),
    })
}

/// A position reference at the measured load angle (within the re-arm window).
fn at_rest(js: &limbact_msgs::sensor_msgs::JointState) -> Option<Reference> {
    js.position
        .get(1)
        .map(|&q| Reference::Position { position_rad: q })
}

/// The plant's (driver's) `/diagnostics` say: nothing latched, still armed, `stops` controlled stops.
fn nothing_latched(probe: &mut Probe, diagnostics: &DiagnosticsReader, node: &str, stops: u64) {
    let kv = diagnostics.wait_for("plant_sim: actuator", Duration::from_secs(10), |kv| {
        kv.get("controlled_stops").map(String::as_str) == Some(&stops.to_string())
            || kv.get("faults").is_some_and(|f| f != "0")
    });
    assert_eq!(kv.get("faults").map(String::as_str), Some("0"), "{kv:?}");
    assert_eq!(kv.get("last_fault").map(String::as_str), Some(""), "{kv:?}");
    assert_eq!(
        kv.get("lifecycle_state").map(String::as_str),
        Some("active"),
        "{kv:?}"
    );
    assert_eq!(get_state(probe, node), "active");
}

/// One controller kind against the realtime plant: started, driven, stopped by SIGINT, started
/// again, driven, stopped by SIGTERM. `valve`: the controller's last command goes to the valve
/// (else the torque reference of the cascade, with the torque loop started first).
fn controller_stops(label: &str, exe: &str, overrides: &[(&str, &str)], valve: bool) {
    let mut graph = Graph::new(label);
    graph.start_node("plant_sim", NS, &[REALTIME]);
    let mut index = 1;
    if !valve {
        graph.start_node("torque_controller", NS, &[REALTIME]);
        index += 1;
    }
    let mut probe = Probe::new(NS, TimeMode::Realtime);
    probe.wait_for_plant(Duration::from_secs(30));
    let diagnostics = DiagnosticsReader::new(&mut probe);
    let node = format!("{NS}/{exe}");
    let plant = format!("{NS}/plant_sim");
    let mut overrides = overrides.to_vec();
    overrides.push(REALTIME);
    for (n, (signal, name)) in SIGNALS.into_iter().enumerate() {
        graph.start_node(exe, NS, &overrides);
        let mut events = Events::new(&mut probe, &node);
        let mut commands = Commands::new(&mut probe, TimeMode::Realtime.recorder_qos());
        assert_eq!(get_state(&mut probe, &node), "active", "autostart");
        // the loop runs: references answered for a while
        let t0 = std::time::Instant::now();
        probe.follow(Duration::from_millis(1500), |_, js| {
            if valve && exe != "torque_controller" {
                None // the diagnostic controller answers its own command only
            } else if valve {
                torque_sine(t0.elapsed().as_secs_f64())
            } else {
                at_rest(js)
            }
        });
        commands.take();
        events.wait_for_writer(&probe, Duration::from_secs(20));
        let log = stop_cleanly(
            &mut graph,
            index,
            signal,
            name,
            &mut [&mut events],
            Some(&mut commands),
        );
        assert!(
            events.wait_for("shutdown", "active", "finalized", Duration::from_secs(5)),
            "{log}"
        );
        let (last, after) = commands
            .wait_for_stop(valve, Duration::from_secs(5))
            .unwrap_or_else(|| {
                panic!(
                    "no command marked {CONTROLLED_STOP_FRAME_ID}: valve {:?} torque {:?}\n{log}",
                    commands.valve_seen.last(),
                    commands.torque_seen.last()
                )
            });
        assert_eq!(last.value, 0.0, "the last command is the safe output");
        assert!(last.stamp.sec > 0, "stamped with a state: {last:?}");
        assert_eq!(after, 0, "nothing after the last safe output");
        eprintln!("FIGURE {exe} {name}: last command {last:?}");
        // long after the plant's 20 ms command timeout: nothing latched
        std::thread::sleep(Duration::from_millis(500));
        // the cascade's torque loop keeps commanding the valve: no controlled stop at the plant
        let stops = if valve { n as u64 + 1 } else { 0 };
        nothing_latched(&mut probe, &diagnostics, &plant, stops);
        index += 1;
    }
    // the plant itself, on SIGINT
    let mut events = Events::new(&mut probe, &plant);
    events.wait_for_writer(&probe, Duration::from_secs(20));
    stop_cleanly(
        &mut graph,
        0,
        libc::SIGINT,
        "SIGINT",
        &mut [&mut events],
        None,
    );
    assert!(events.wait_for("shutdown", "active", "finalized", Duration::from_secs(5)));
}

#[test]
fn the_torque_controller_and_the_plant_stop_cleanly_on_sigint_and_sigterm() {
    let _serial = serial();
    if !isolate("the_torque_controller_and_the_plant_stop_cleanly_on_sigint_and_sigterm") {
        return;
    }
    controller_stops("shutdown-torque", "torque_controller", &[], true);
}

#[test]
fn the_position_controller_stops_cleanly_with_0_nm_to_the_torque_loop() {
    let _serial = serial();
    if !isolate("the_position_controller_stops_cleanly_with_0_nm_to_the_torque_loop") {
        return;
    }
    controller_stops(
        "shutdown-position",
        "position_controller",
        &[("mode", "mb_cascade")],
        false,
    );
}

#[test]
fn the_diagnostic_controller_stops_cleanly_on_sigint_and_sigterm() {
    let _serial = serial();
    if !isolate("the_diagnostic_controller_stops_cleanly_on_sigint_and_sigterm") {
        return;
    }
    controller_stops("shutdown-diagnostic", "diagnostic_controller", &[], true);
}

#[test]
fn the_plant_stops_cleanly_on_sigterm_and_a_second_signal_ends_it_at_once() {
    let _serial = serial();
    if !isolate("the_plant_stops_cleanly_on_sigterm_and_a_second_signal_ends_it_at_once") {
        return;
    }
    let mut graph = Graph::new("shutdown-plant");
    graph.start_node("plant_sim", NS, &[REALTIME]);
    let mut probe = Probe::new(NS, TimeMode::Realtime);
    probe.wait_for_plant(Duration::from_secs(30));
    let mut events = Events::new(&mut probe, &format!("{NS}/plant_sim"));
    events.wait_for_writer(&probe, Duration::from_secs(20));
    stop_cleanly(
        &mut graph,
        0,
        libc::SIGTERM,
        "SIGTERM",
        &mut [&mut events],
        None,
    );
    assert!(events.wait_for("shutdown", "active", "finalized", Duration::from_secs(5)));
    // a second signal during the shutdown (it lingers 200 ms for DDS): at once, 128 + SIGINT
    graph.start_node("plant_sim", NS, &[REALTIME]);
    assert!(graph.wait_for_log(1, "running", Duration::from_secs(10)));
    graph.signal(1, libc::SIGINT);
    assert!(graph.wait_for_log(1, "shutting down on SIGINT", Duration::from_secs(5)));
    graph.signal(1, libc::SIGINT);
    let status = graph.wait_exit(1, Duration::from_secs(5)).expect("exited");
    let log = graph.log(1);
    assert_eq!(status.code(), Some(130), "{status}\n{log}");
    assert!(
        log.contains("SIGINT during the shutdown: exiting at once (status 130)"),
        "{log}"
    );
    eprintln!("--- second SIGINT: exit status {status}");
}

#[test]
fn the_container_stops_every_hosted_node_cleanly() {
    let _serial = serial();
    if !isolate("the_container_stops_every_hosted_node_cleanly") {
        return;
    }
    let mut graph = Graph::new("shutdown-container");
    let mut probe = Probe::new(NS, TimeMode::Realtime);
    let hosted = ["plant_sim", "torque_controller", "position_controller"];
    for (n, (signal, name)) in SIGNALS.into_iter().enumerate() {
        graph.start_container(&hosted.join(","), NS, &["-p", "time_mode:=realtime"]);
        probe.wait_for_plant(Duration::from_secs(30));
        let mut events: Vec<Events> = hosted
            .iter()
            .map(|h| Events::new(&mut probe, &format!("{NS}/{h}")))
            .collect();
        let mut commands = Commands::new(&mut probe, TimeMode::Realtime.recorder_qos());
        std::thread::sleep(Duration::from_millis(1000));
        probe.follow(Duration::from_millis(1000), |_, js| at_rest(js));
        for e in &events {
            e.wait_for_writer(&probe, Duration::from_secs(20));
        }
        let mut refs: Vec<&mut Events> = events.iter_mut().collect();
        let log = stop_cleanly(&mut graph, n, signal, name, &mut refs, Some(&mut commands));
        for (e, h) in events.iter_mut().zip(hosted) {
            assert!(
                e.wait_for("shutdown", "active", "finalized", Duration::from_secs(5)),
                "{h}\n{log}"
            );
        }
        let (last, _) = commands
            .wait_for_stop(true, Duration::from_secs(5))
            .expect("the torque loop's last safe output");
        assert_eq!(last.value, 0.0);
        assert_eq!(log.matches("shutting down on").count(), 3, "{log}");
    }
}

#[test]
fn the_driver_on_the_emulator_stops_cleanly_and_latches_nothing_for_a_controllers_stop() {
    let _serial = serial();
    if !isolate_with(
        "the_driver_on_the_emulator_stops_cleanly_and_latches_nothing_for_a_controllers_stop",
        VETH_SETUP,
    ) {
        return;
    }
    let driver = format!("{NS}/joint_driver");
    let mut probe = Probe::new(NS, TimeMode::Realtime);
    let diagnostics = DiagnosticsReader::new(&mut probe);
    let mut graph = Graph::new("shutdown-driver");
    let mut emulator = Emulator::start(&["--mechanics", "rigid", "--load", "blocked"]);
    for (n, (signal, name)) in SIGNALS.into_iter().enumerate() {
        let from = emulator.lines().len();
        graph.start_node(
            "joint_driver",
            NS,
            &[
                ("interface", DRIVER_IF),
                ("mechanics", "rigid"),
                ("safety.command_timeout_s", "0.2"),
                ("frame_deadline_s", "0.05"),
            ],
        );
        let driver_index = 2 * n;
        probe.wait_for_plant(Duration::from_secs(30));
        let mut events = Events::new(&mut probe, &driver);
        // a controller's clean stop is not a fault of the driver
        graph.start_node("torque_controller", NS, &[REALTIME]);
        let mut commands = Commands::new(&mut probe, TimeMode::Realtime.recorder_qos());
        let t0 = std::time::Instant::now();
        probe.follow(Duration::from_millis(1500), |_, _| {
            torque_sine(t0.elapsed().as_secs_f64())
        });
        events.wait_for_writer(&probe, Duration::from_secs(20));
        stop_cleanly(
            &mut graph,
            driver_index + 1,
            signal,
            name,
            &mut [],
            Some(&mut commands),
        );
        let (last, _) = commands
            .wait_for_stop(true, Duration::from_secs(5))
            .expect("the controller's last safe output");
        assert_eq!(last.value, 0.0);
        std::thread::sleep(Duration::from_millis(500));
        let kv = diagnostics.wait_for("joint_driver: actuator", Duration::from_secs(10), |_| true);
        assert_eq!(kv.get("faults").map(String::as_str), Some("0"), "{kv:?}");
        assert_eq!(get_state(&mut probe, &driver), "active", "{kv:?}");
        // the driver itself: 0 V and enable off, then out of OP
        stop_cleanly(
            &mut graph,
            driver_index,
            signal,
            name,
            &mut [&mut events],
            None,
        );
        assert!(events.wait_for("shutdown", "active", "finalized", Duration::from_secs(5)));
        assert!(
            emulator
                .wait_for_from(from, "enable off", Duration::from_secs(5))
                .is_some(),
            "{}",
            emulator.text()
        );
    }
    emulator.kill();
}
