//! The node graph over DDS (loopback-only namespaces): lockstep runs equal the in-process closed
//! loop bit for bit, a position step settles, live parameter changes, resets, and two joints side by
//! side.

use limbact_experiments::{ClosedLoop, LoopKind, Setup};
use limbact_hydraulics::{LoadCondition, Mechanics};
use limbact_node::TimeMode;
use limbact_tests::graph::params_file;
use limbact_tests::probe::{Recording, Reference};
use limbact_tests::{isolate, Graph, Probe};
use std::time::Duration;

const DRIVE_TIMEOUT: Duration = Duration::from_secs(120);

/// One graph at a time: on a 2-core machine several graphs at once starve each other.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

fn reference_setup() -> Setup {
    let files: Vec<_> = [
        "plant_sim.yaml",
        "torque_controller.yaml",
        "position_controller.yaml",
    ]
    .iter()
    .map(|f| limbact_params::ParamsFile::load(params_file(f)).unwrap())
    .collect();
    Setup::load(&files).unwrap()
}

/// The same run in-process: (valve command, true chamber pressure A, measured q_load) per period.
fn in_process(
    setup: &Setup,
    kind: LoopKind,
    periods: usize,
    reference: impl Fn(usize) -> Reference,
) -> Vec<(f64, f64, f64)> {
    let mut cl = ClosedLoop::new(setup, kind).unwrap();
    (0..periods)
        .map(|k| {
            let (r, rate) = match reference(k) {
                Reference::Torque {
                    torque_nm,
                    rate_nm_s,
                } => (torque_nm, rate_nm_s),
                Reference::Position { position_rad } => (position_rad, 0.0),
            };
            let s = cl.step(r, rate).unwrap();
            (s.u_v, s.truth.chamber_pressure_a_pa, s.measured.q_load_rad)
        })
        .collect()
}

fn assert_bit_identical(rec: &Recording, expected: &[(f64, f64, f64)], graph: &Graph) {
    assert_eq!(rec.valve_v.len(), expected.len());
    for (k, (u, pa, ql)) in expected.iter().enumerate() {
        assert_eq!(
            rec.valve_v[k].to_bits(),
            u.to_bits(),
            "valve command differs at period {k}: graph {} vs in-process {u}\n{}",
            rec.valve_v[k],
            graph.logs()
        );
        assert_eq!(
            rec.hydraulic[k].chamber_pressure_a_pa.to_bits(),
            pa.to_bits(),
            "P_A differs at period {k}"
        );
        assert_eq!(
            rec.joints[k].position[1].to_bits(),
            ql.to_bits(),
            "measured q_load differs at period {k}"
        );
    }
}

fn torque_step(k: usize) -> Reference {
    Reference::Torque {
        torque_nm: if k >= 5 { 10.0 } else { 0.0 },
        rate_nm_s: 0.0,
    }
}

/// The lockstep period of the graph's parameter files, ns.
const PERIOD_NS: u64 = 1_000_000;

fn torque_step_matches_in_process(mechanics: &str, mode: &str, send_ahead: bool) {
    let ns = "/t";
    let mut graph = Graph::new(mode);
    graph
        .start_node(
            "plant_sim",
            ns,
            &[("mechanics", mechanics), ("load", "blocked")],
        )
        .start_node("torque_controller", ns, &[("mode", mode)]);
    let mut probe = Probe::new(ns, TimeMode::Lockstep);
    if send_ahead {
        probe.send_ahead(PERIOD_NS);
    }
    probe.wait_for_plant(Duration::from_secs(30));
    let periods = 300;
    let rec = probe.drive(periods, torque_step, DRIVE_TIMEOUT);
    graph.check_alive().unwrap();

    let mut setup = reference_setup();
    setup.plant.mechanics = mechanics.parse().unwrap();
    setup.plant.load = LoadCondition::Blocked;
    setup.torque.mode = mode.parse().unwrap();
    let expected = in_process(&setup, LoopKind::Torque, periods, torque_step);
    assert_bit_identical(&rec, &expected, &graph);
    // and it did something: the torque rose towards the step
    let last = rec.hydraulic.last().unwrap();
    let torque = if mechanics == "seha" {
        last.spring_torque_nm
    } else {
        last.actuator_torque_nm
    };
    assert!(torque > 5.0, "torque after 0.3 s: {torque}");
}

#[test]
fn lockstep_mb_torque_step_equals_the_in_process_loop_bit_for_bit() {
    let _serial = serial();
    if isolate("lockstep_mb_torque_step_equals_the_in_process_loop_bit_for_bit") {
        torque_step_matches_in_process("rigid", "mb", false);
    }
}

#[test]
fn lockstep_seha_torque_step_equals_the_in_process_loop_bit_for_bit() {
    let _serial = serial();
    if isolate("lockstep_seha_torque_step_equals_the_in_process_loop_bit_for_bit") {
        torque_step_matches_in_process("seha", "seha_pi", false);
    }
}

/// Decision 0016: the reference of period k+1 sent when period k's state is seen (so it reaches
/// the controller before period k is answered) gives the same numbers bit for bit.
#[test]
fn lockstep_mb_torque_step_with_references_sent_ahead_equals_the_in_process_loop_bit_for_bit() {
    let _serial = serial();
    if isolate(
        "lockstep_mb_torque_step_with_references_sent_ahead_equals_the_in_process_loop_bit_for_bit",
    ) {
        torque_step_matches_in_process("rigid", "mb", true);
    }
}

#[test]
fn lockstep_mb_position_step_settles_and_equals_the_in_process_loop() {
    let _serial = serial();
    if isolate("lockstep_mb_position_step_settles_and_equals_the_in_process_loop") {
        position_step_matches_in_process(false);
    }
}

/// Decision 0016: the cascade with the position reference sent one period ahead (3 hops per
/// period) equals the in-process loop bit for bit.
#[test]
fn lockstep_mb_position_step_with_references_sent_ahead_equals_the_in_process_loop() {
    let _serial = serial();
    if isolate("lockstep_mb_position_step_with_references_sent_ahead_equals_the_in_process_loop") {
        position_step_matches_in_process(true);
    }
}

fn position_step_matches_in_process(send_ahead: bool) {
    let ns = "/t";
    let mut graph = Graph::new("pos");
    graph
        .start_node(
            "plant_sim",
            "/t",
            &[("mechanics", "rigid"), ("load", "free")],
        )
        .start_node("torque_controller", "/t", &[("mode", "mb")])
        .start_node("position_controller", "/t", &[("mode", "mb_cascade")]);
    let mut probe = Probe::new(ns, TimeMode::Lockstep);
    if send_ahead {
        probe.send_ahead(PERIOD_NS);
    }
    probe.wait_for_plant(Duration::from_secs(30));
    // a fresh reference near the current state first: the controllers arm on it (docs/decisions/0007)
    let step = |k: usize| Reference::Position {
        position_rad: if k >= 5 { 0.05 } else { 0.0 },
    };
    let periods = 800;
    let rec = probe.drive(periods, step, DRIVE_TIMEOUT);
    graph.check_alive().unwrap();
    let mut setup = reference_setup();
    setup.plant.mechanics = Mechanics::Rigid;
    setup.plant.load = LoadCondition::Free;
    setup.torque.mode = limbact_control::TorqueMode::Mb;
    setup.position.mode = limbact_control::PositionMode::MbCascade;
    let expected = in_process(&setup, LoopKind::Position, periods, step);
    assert_bit_identical(&rec, &expected, &graph);
    let q_final = rec.joints.last().unwrap().position[1];
    assert!(
        (q_final - 0.05).abs() < 0.05 * 0.05,
        "q_load after 0.8 s = {q_final}"
    );
}

/// Anti-windup across the cascade on the graph (decision 0013): a 1 rad step saturates the MB torque
/// loop; the position controller must hold its integrator on the torque controller's
/// `saturation_direction` exactly as the in-process loop does, so the lockstep run stays
/// bit-identical to the in-process loop *with* the rule, which differs from the loop without it.
#[test]
fn lockstep_position_controller_holds_its_integrator_on_the_torque_loops_saturation() {
    let _serial = serial();
    if !isolate("lockstep_position_controller_holds_its_integrator_on_the_torque_loops_saturation")
    {
        return;
    }
    let ns = "/t";
    let mut graph = Graph::new("windup");
    graph
        .start_node(
            "plant_sim",
            "/t",
            &[("mechanics", "rigid"), ("load", "free")],
        )
        .start_node("torque_controller", "/t", &[("mode", "mb")])
        .start_node("position_controller", "/t", &[("mode", "mb_cascade")]);
    let mut probe = Probe::new(ns, TimeMode::Lockstep);
    probe.wait_for_plant(Duration::from_secs(30));
    let step = |k: usize| Reference::Position {
        position_rad: if k >= 5 { 1.0 } else { 0.0 },
    };
    let periods = 600;
    let rec = probe.drive(periods, step, DRIVE_TIMEOUT);
    graph.check_alive().unwrap();
    let mut setup = reference_setup();
    setup.plant.mechanics = Mechanics::Rigid;
    setup.plant.load = LoadCondition::Free;
    setup.torque.mode = limbact_control::TorqueMode::Mb;
    setup.position.mode = limbact_control::PositionMode::MbCascade;
    let expected = in_process(&setup, LoopKind::Position, periods, step);
    // the rule matters in this run: the torque loop saturates, and without the rule the in-process
    // loop takes another path
    let (mut with, mut without) = (
        ClosedLoop::new(&setup, LoopKind::Position).unwrap(),
        ClosedLoop::new(&setup, LoopKind::Position).unwrap(),
    );
    without.cascade_antiwindup = false;
    let mut saturated = 0;
    let mut first_difference = None;
    for k in 0..periods {
        let r = if k >= 5 { 1.0 } else { 0.0 };
        let (a, b) = (with.step(r, 0.0).unwrap(), without.step(r, 0.0).unwrap());
        saturated += (a.torque_loop.saturation_direction != 0.0) as usize;
        if first_difference.is_none() && a.u_v.to_bits() != b.u_v.to_bits() {
            first_difference = Some(k);
        }
    }
    eprintln!(
        "FIGURE 1 rad lockstep step: torque loop saturated in {saturated} of {periods} periods; without the rule the valve command departs at period {first_difference:?}"
    );
    assert!(saturated >= 20, "saturated samples: {saturated}");
    assert!(first_difference.is_some());
    assert_bit_identical(&rec, &expected, &graph);
}

fn seha_graph(graph: &mut Graph, ns: &str, extra_plant: &[(&str, &str)]) {
    let mut plant = vec![("mechanics", "seha"), ("load", "blocked")];
    plant.extend_from_slice(extra_plant);
    graph.start_node("plant_sim", ns, &plant).start_node(
        "torque_controller",
        ns,
        &[("mode", "seha_pi")],
    );
}

/// p_term / error of the latest controller state (the P gain in use at that sample).
fn gain_in_use(probe: &Probe) -> f64 {
    let states = probe.torque_states();
    let s = states.last().expect("controller state");
    assert!(s.torque_error_nm.abs() > 1e-6, "{s:?}");
    s.p_term_v / s.torque_error_nm
}

#[test]
fn a_live_gain_change_acts_at_the_next_sample_and_a_bad_one_changes_nothing() {
    let _serial = serial();
    if !isolate("a_live_gain_change_acts_at_the_next_sample_and_a_bad_one_changes_nothing") {
        return;
    }
    let mut graph = Graph::new("params");
    seha_graph(&mut graph, "/t", &[]);
    let mut probe = Probe::new("/t", TimeMode::Lockstep);
    probe.wait_for_plant(Duration::from_secs(30));
    probe.drive(50, torque_step, DRIVE_TIMEOUT);
    std::thread::sleep(Duration::from_millis(100));
    assert!((gain_in_use(&probe) - 0.5).abs() < 1e-12);

    // ros2 param set /t/torque_controller seha_pi.p 1.0
    let (ok, reason) = probe.set_double("/t/torque_controller", "seha_pi.p", 1.0);
    assert!(ok, "{reason}");
    probe.drive(1, torque_step, DRIVE_TIMEOUT);
    std::thread::sleep(Duration::from_millis(100));
    let g = gain_in_use(&probe);
    assert!(
        (g - 1.0).abs() < 1e-12,
        "new gain not in use at the next sample: {g}\n{}",
        graph.logs()
    );

    // refused: out of the library's range, an inconsistent pair, a wrong type, an unknown mode
    let (ok, reason) = probe.set_double("/t/torque_controller", "seha_pi.p", -1.0);
    assert!(!ok && reason.contains("seha_pi.p"), "{reason}");
    let (ok, reason) = probe.set_double("/t/torque_controller", "seha_pi.u_clamp_min", 20.0);
    assert!(!ok && reason.contains("u_clamp_min"), "{reason}");
    let (ok, reason) = probe.set_string("/t/torque_controller", "seha_pi.p", "fast");
    assert!(!ok && reason.contains("seha_pi.p"), "{reason}");
    let (ok, reason) = probe.set_string("/t/torque_controller", "mode", "fast");
    assert!(!ok && reason.contains("mode"), "{reason}");
    let (ok, reason) = probe.set_double("/t/plant_sim", "fluid.bulk_modulus_pa", 1.0e9);
    assert!(!ok && reason.contains("read-only"), "{reason}");
    probe.drive(1, torque_step, DRIVE_TIMEOUT);
    std::thread::sleep(Duration::from_millis(100));
    assert!(
        (gain_in_use(&probe) - 1.0).abs() < 1e-12,
        "a refused set changed the gain"
    );
    graph.check_alive().unwrap();
}

#[test]
fn after_a_reset_the_same_lockstep_run_gives_the_same_numbers() {
    let _serial = serial();
    if !isolate("after_a_reset_the_same_lockstep_run_gives_the_same_numbers") {
        return;
    }
    let mut graph = Graph::new("repeat");
    seha_graph(&mut graph, "/t", &[]);
    let mut probe = Probe::new("/t", TimeMode::Lockstep);
    probe.wait_for_plant(Duration::from_secs(30));
    let first = probe.drive(200, torque_step, DRIVE_TIMEOUT);
    // the documented order (decision 0007): the controller first, then the plant; a controller
    // still armed would answer the plant's fresh state with its old reference
    for node in ["/t/torque_controller", "/t/plant_sim"] {
        let r = probe.reset(node);
        assert!(r.success, "{node}: {}", r.message);
    }
    let second = probe.drive(200, torque_step, DRIVE_TIMEOUT);
    assert!(
        second.stamps[0] > first.stamps[199],
        "time ran backwards across the reset"
    );
    for k in 0..200 {
        assert_eq!(
            first.valve_v[k].to_bits(),
            second.valve_v[k].to_bits(),
            "period {k}"
        );
        assert_eq!(
            first.hydraulic[k].spring_torque_nm.to_bits(),
            second.hydraulic[k].spring_torque_nm.to_bits(),
            "period {k}"
        );
    }
}

#[test]
fn two_joints_in_one_graph_run_side_by_side_without_crosstalk() {
    let _serial = serial();
    if !isolate("two_joints_in_one_graph_run_side_by_side_without_crosstalk") {
        return;
    }
    let mut graph = Graph::new("two");
    // the elbow: MB on the rigid actuator; the shoulder: SEHA with a higher supply pressure
    graph
        .start_node(
            "plant_sim",
            "/elbow",
            &[("mechanics", "rigid"), ("load", "blocked")],
        )
        .start_node("torque_controller", "/elbow", &[("mode", "mb")]);
    seha_graph(&mut graph, "/shoulder", &[("supply_pressure_pa", "1.0e7")]);
    let mut elbow = Probe::new("/elbow", TimeMode::Lockstep);
    let mut shoulder = Probe::new("/shoulder", TimeMode::Lockstep);
    elbow.wait_for_plant(Duration::from_secs(30));
    shoulder.wait_for_plant(Duration::from_secs(30));
    // interleave the two so that both graphs run at once
    let mut e_rec = Vec::new();
    let mut s_rec = Vec::new();
    for chunk in 0..4 {
        e_rec.push(elbow.drive(50, |k| torque_step(k + 50 * chunk), DRIVE_TIMEOUT));
        s_rec.push(shoulder.drive(50, |k| torque_step(k + 50 * chunk), DRIVE_TIMEOUT));
    }
    let flatten =
        |recs: &[Recording]| -> Vec<f64> { recs.iter().flat_map(|r| r.valve_v.clone()).collect() };
    let mut setup = reference_setup();
    setup.plant.mechanics = Mechanics::Rigid;
    setup.plant.load = LoadCondition::Blocked;
    setup.torque.mode = limbact_control::TorqueMode::Mb;
    let expected_elbow: Vec<f64> = in_process(&setup, LoopKind::Torque, 200, torque_step)
        .iter()
        .map(|e| e.0)
        .collect();
    let mut setup = reference_setup();
    setup.plant.mechanics = Mechanics::Seha;
    setup.plant.load = LoadCondition::Blocked;
    setup.plant.supply_pressure_pa = 1.0e7;
    setup.torque.mode = limbact_control::TorqueMode::SehaPi;
    let expected_shoulder: Vec<f64> = in_process(&setup, LoopKind::Torque, 200, torque_step)
        .iter()
        .map(|e| e.0)
        .collect();
    assert_eq!(
        flatten(&e_rec),
        expected_elbow,
        "elbow differs from its own in-process run\n{}",
        graph.logs()
    );
    assert_eq!(
        flatten(&s_rec),
        expected_shoulder,
        "shoulder differs from its own in-process run"
    );
    assert_ne!(expected_elbow, expected_shoulder);
    // each namespace only saw its own plant's supply pressure
    assert!(s_rec
        .iter()
        .all(|r| r.hydraulic.iter().all(|h| h.supply_pressure_pa == 1.0e7)));
    assert!(e_rec
        .iter()
        .all(|r| r.hydraulic.iter().all(|h| h.supply_pressure_pa == 7.0e6)));
}

#[test]
fn the_mbff_controller_beyond_the_paper_runs_on_the_graph_and_meets_the_rise_target() {
    let _serial = serial();
    if !isolate("the_mbff_controller_beyond_the_paper_runs_on_the_graph_and_meets_the_rise_target")
    {
        return;
    }
    let mut graph = Graph::new("mbff");
    graph
        .start_node(
            "plant_sim",
            "/t",
            &[("mechanics", "rigid"), ("load", "free")],
        )
        .start_node("torque_controller", "/t", &[("mode", "mb_feedforward")])
        .start_node("position_controller", "/t", &[("mode", "mb_trajectory")]);
    let mut probe = Probe::new("/t", TimeMode::Lockstep);
    probe.wait_for_plant(Duration::from_secs(30));
    let step_at = 5;
    let step = move |k: usize| Reference::Position {
        position_rad: if k >= step_at { 0.05 } else { 0.0 },
    };
    let periods = 300;
    let rec = probe.drive(periods, step, DRIVE_TIMEOUT);
    graph.check_alive().unwrap();
    let mut setup = reference_setup();
    setup.plant.mechanics = Mechanics::Rigid;
    setup.plant.load = LoadCondition::Free;
    setup.torque.mode = limbact_control::TorqueMode::MbFeedforward;
    setup.position.mode = limbact_control::PositionMode::MbTrajectory;
    let expected = in_process(&setup, LoopKind::Position, periods, step);
    assert_bit_identical(&rec, &expected, &graph);
    let t: Vec<f64> = (0..periods).map(|k| k as f64 * 1e-3).collect();
    let q: Vec<f64> = rec.joints.iter().map(|j| j.position[1]).collect();
    let m = limbact_experiments::metrics::step_metrics(&t, &q, 0.05, step_at as f64 * 1e-3);
    eprintln!("FIGURE MBFF on the lockstep graph, 50 mrad: {m:?}");
    assert!(
        m.rise_time_s.unwrap() <= 0.020 && m.overshoot_ratio <= 1.05,
        "{m:?}"
    );
}
