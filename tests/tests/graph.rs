//! The node graph over DDS (loopback-only namespaces): lockstep runs equal the in-process closed
//! loop bit for bit, a position step settles, live parameter changes, resets, and two joints side by
//! side.

use limbact_experiments::{ClosedLoop, LoopKind, Setup};
use limbact_hydraulics::{LoadCondition, Mechanics};
use limbact_system_tests::graph::params_file;
use limbact_system_tests::probe::{Recording, Reference};
use limbact_system_tests::{isolate, Graph, Probe};
use std::time::Duration;

const DRIVE_TIMEOUT: Duration = Duration::from_secs(120);

fn reference_setup() -> Setup {
    let files: Vec<_> = ["plant_sim.yaml", "torque_controller.yaml", "position_controller.yaml"].iter().map(|f| limbact_params::ParamsFile::load(params_file(f)).unwrap()).collect();
    Setup::load(&files).unwrap()
}

/// The same run in-process: (valve command, true chamber pressure A, measured q_load) per period.
fn in_process(setup: &Setup, kind: LoopKind, periods: usize, reference: impl Fn(usize) -> Reference) -> Vec<(f64, f64, f64)> {
    let mut cl = ClosedLoop::new(setup, kind).unwrap();
    (0..periods)
        .map(|k| {
            let (r, rate) = match reference(k) {
                Reference::Torque { torque_nm, rate_nm_s } => (torque_nm, rate_nm_s),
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
        assert_eq!(rec.valve_v[k].to_bits(), u.to_bits(), "valve command differs at period {k}: graph {} vs in-process {u}\n{}", rec.valve_v[k], graph.logs());
        assert_eq!(rec.hydraulic[k].chamber_pressure_a_pa.to_bits(), pa.to_bits(), "P_A differs at period {k}");
        assert_eq!(rec.joints[k].position[1].to_bits(), ql.to_bits(), "measured q_load differs at period {k}");
    }
}

fn torque_step(k: usize) -> Reference {
    Reference::Torque { torque_nm: if k >= 5 { 10.0 } else { 0.0 }, rate_nm_s: 0.0 }
}

fn torque_step_matches_in_process(mechanics: &str, mode: &str) {
    let ns = "/t";
    let mut graph = Graph::new(mode);
    graph
        .start("plant_sim", &["--params-file", &params_file("plant_sim.yaml"), "-r", &format!("__ns:={ns}"), "-p", &format!("mechanics:={mechanics}"), "-p", "load:=blocked"])
        .start("torque_controller", &["--params-file", &params_file("torque_controller.yaml"), "-r", &format!("__ns:={ns}"), "-p", &format!("mode:={mode}")]);
    let mut probe = Probe::new(ns);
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
    let torque = if mechanics == "seha" { last.spring_torque_nm } else { last.actuator_torque_nm };
    assert!(torque > 5.0, "torque after 0.3 s: {torque}");
}

#[test]
fn lockstep_mb_torque_step_equals_the_in_process_loop_bit_for_bit() {
    if isolate("lockstep_mb_torque_step_equals_the_in_process_loop_bit_for_bit") {
        torque_step_matches_in_process("rigid", "mb");
    }
}

#[test]
fn lockstep_seha_torque_step_equals_the_in_process_loop_bit_for_bit() {
    if isolate("lockstep_seha_torque_step_equals_the_in_process_loop_bit_for_bit") {
        torque_step_matches_in_process("seha", "seha_pi");
    }
}

#[test]
fn lockstep_mb_position_step_settles_and_equals_the_in_process_loop() {
    if !isolate("lockstep_mb_position_step_settles_and_equals_the_in_process_loop") {
        return;
    }
    let ns = "/t";
    let mut graph = Graph::new("pos");
    graph
        .start("plant_sim", &["--params-file", &params_file("plant_sim.yaml"), "-r", "__ns:=/t", "-p", "mechanics:=rigid", "-p", "load:=free"])
        .start("torque_controller", &["--params-file", &params_file("torque_controller.yaml"), "-r", "__ns:=/t", "-p", "mode:=mb"])
        .start("position_controller", &["--params-file", &params_file("position_controller.yaml"), "-r", "__ns:=/t", "-p", "mode:=mb_cascade"]);
    let mut probe = Probe::new(ns);
    probe.wait_for_plant(Duration::from_secs(30));
    let step = |_k: usize| Reference::Position { position_rad: 0.05 };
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
    assert!((q_final - 0.05).abs() < 0.05 * 0.05, "q_load after 0.8 s = {q_final}");
}
