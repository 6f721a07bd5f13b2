//! Every node of the joint is a managed node (issue 29 item 2, decision 0019): with `autostart:
//! false` the plant and the controllers start unconfigured and answer nothing; a lifecycle manager
//! brings the graph up in order (configure all, then activate all) and the loop runs; deactivate
//! sends the safe output and stops answering, cleanup returns to unconfigured. Over DDS, in the
//! test's own loopback-only namespace, in realtime, as `ros2 lifecycle` drives it.

use limbact_node::TimeMode;
use limbact_tests::managed::{change_state, get_state, Commands, Events};
use limbact_tests::probe::{DiagnosticsReader, Reference};
use limbact_tests::{isolate, Graph, Probe};
use std::time::Duration;

const NS: &str = "/t";
const NODES: [&str; 3] = ["plant_sim", "torque_controller", "position_controller"];

#[test]
fn an_ordered_bring_up_configures_all_then_activates_all_and_the_loop_runs() {
    if !isolate("an_ordered_bring_up_configures_all_then_activates_all_and_the_loop_runs") {
        return;
    }
    let mut graph = Graph::new("lifecycle-ordered");
    for n in NODES {
        graph.start_node(n, NS, &[("time_mode", "realtime"), ("autostart", "false")]);
    }
    let mut probe = Probe::new(NS, TimeMode::Realtime);
    let names: Vec<String> = NODES.iter().map(|n| format!("{NS}/{n}")).collect();
    let mut events: Vec<Events> = names.iter().map(|n| Events::new(&mut probe, n)).collect();
    let mut commands = Commands::new(&mut probe, TimeMode::Realtime.recorder_qos());
    for n in &names {
        assert_eq!(get_state(&mut probe, n), "unconfigured", "{n}");
    }
    // unconfigured controllers answer nothing (the plant publishes its sensors in every state)
    probe.wait_for_plant(Duration::from_secs(30));
    probe.follow(Duration::from_millis(500), |_, _| None);
    commands.take();
    assert!(
        commands.valve_seen.is_empty() && commands.torque_seen.is_empty(),
        "an unconfigured controller answered: {:?} {:?}",
        commands.valve_seen.last(),
        commands.torque_seen.last()
    );
    assert!(
        !change_state(&mut probe, &names[1], "activate"),
        "activate before configure"
    );
    // configure all, then activate all
    for n in &names {
        assert!(change_state(&mut probe, n, "configure"), "configure {n}");
        eprintln!("{n}: configure -> {}", get_state(&mut probe, n));
    }
    for n in &names {
        assert_eq!(get_state(&mut probe, n), "inactive", "{n}");
    }
    for n in &names {
        assert!(change_state(&mut probe, n, "activate"), "activate {n}");
        eprintln!("{n}: activate -> {}", get_state(&mut probe, n));
    }
    for (e, n) in events.iter_mut().zip(&names) {
        assert!(
            e.wait_for(
                "configure",
                "unconfigured",
                "inactive",
                Duration::from_secs(5)
            ),
            "{n}"
        );
        assert!(
            e.wait_for("activate", "inactive", "active", Duration::from_secs(5)),
            "{n}"
        );
    }
    // the loop runs: a position step of 10 mrad from where the arm rests moves the joint
    let mut start_q = None;
    let (seen, valve) = probe.follow(Duration::from_millis(2000), |t, js| {
        let q = *start_q.get_or_insert(js.position.get(1).copied()?);
        Some(Reference::Position {
            position_rad: if t > 0.5 { q + 0.01 } else { q },
        })
    });
    commands.take();
    assert!(!seen.is_empty());
    assert!(
        valve.iter().any(|(_, u)| *u != 0.0),
        "the torque loop drives the valve after the ordered bring-up ({} commands)",
        valve.len()
    );
    assert!(!commands.torque_seen.is_empty(), "the cascade answers");
    // deactivate the torque loop: its last safe output, then nothing; the plant latches nothing
    assert!(change_state(&mut probe, &names[1], "deactivate"));
    let (last, after) = commands
        .wait_for_stop(true, Duration::from_secs(5))
        .expect("the safe output at deactivate");
    assert_eq!((last.value, after), (0.0, 0));
    let diagnostics = DiagnosticsReader::new(&mut probe);
    probe.follow(Duration::from_millis(500), |_, _| None);
    commands.take();
    let kv = diagnostics.wait_for("plant_sim: actuator", Duration::from_secs(10), |kv| {
        kv.get("controlled_stops").is_some_and(|c| c != "0")
    });
    assert_eq!(kv.get("faults").map(String::as_str), Some("0"), "{kv:?}");
    assert_eq!(get_state(&mut probe, &names[0]), "active");
    assert!(
        commands
            .valve_seen
            .iter()
            .rev()
            .take_while(|c| c.frame_id.is_empty())
            .next()
            .is_none(),
        "no valve command after the deactivated controller's last"
    );
    // cleanup: back to unconfigured; configure and activate again drive the plant with no reset
    // of the plant (the position loop, whose integrator ran on alone, is re-activated too: a
    // re-activated torque loop follows only a reference near the measured torque, decision 0007)
    assert!(change_state(&mut probe, &names[1], "cleanup"));
    assert_eq!(get_state(&mut probe, &names[1]), "unconfigured");
    assert!(change_state(&mut probe, &names[2], "deactivate"));
    assert!(change_state(&mut probe, &names[1], "configure"));
    assert!(change_state(&mut probe, &names[1], "activate"));
    assert!(change_state(&mut probe, &names[2], "activate"));
    // up to 5 s: on a loaded VM the first second after the re-activation can pass before the
    // cascade has re-armed on a reference near the measured state (CI saw one such run)
    let driven = (0..5).any(|_| {
        let (_, valve) = probe.follow(Duration::from_millis(1000), |_, js| {
            js.position
                .get(1)
                .map(|&q| Reference::Position { position_rad: q })
        });
        valve.iter().any(|(_, u)| *u != 0.0)
    });
    assert!(
        driven,
        "the re-activated torque loop drives the plant without a reset (within 5 s)"
    );
    assert_eq!(get_state(&mut probe, &names[0]), "active");
    graph.check_alive().unwrap();
}
