//! The joint across two hosts over DDS (issue 28): the robot PC (plant and both controllers) and
//! the lab PC (the probe that sends references and records, as the scenario and recorders do) are
//! two network namespaces joined by a veth pair this test makes (`limbact_tests::hosts`). Lockstep
//! runs equal the in-process closed loop bit for bit, also over a link that loses 1 % of the
//! packets each way and when the cable is pulled for 2 s in the middle of the run.

use limbact_experiments::LoopKind;
use limbact_hydraulics::{LoadCondition, Mechanics};
use limbact_node::TimeMode;
use limbact_ros::env::DiscoveryRange;
use limbact_tests::hosts::{set_lab_link, with_robot_host, with_robot_host_over, RobotProcess};
use limbact_tests::lockstep::{assert_bit_identical, in_process, reference_setup};
use limbact_tests::probe::Reference;
use limbact_tests::{Graph, Probe};
use std::time::{Duration, Instant};

const NS: &str = "/t";
const PERIODS: usize = 800;

/// One run at a time: on a 2-core machine two graphs at once starve each other.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

fn robot_pc() -> Vec<RobotProcess> {
    vec![
        RobotProcess::node("plant_sim", NS, &[("mechanics", "rigid"), ("load", "free")]),
        RobotProcess::node("torque_controller", NS, &[("mode", "mb")]),
        RobotProcess::node("position_controller", NS, &[("mode", "mb_cascade")]),
    ]
}

fn step(k: usize) -> Reference {
    Reference::Position {
        position_rad: if k >= 5 { 0.05 } else { 0.0 },
    }
}

/// On the lab host: drives the position cascade on the robot host in lockstep; `at_period` is
/// called once per period with its index (before its reference is sent).
fn drive_from_the_lab(mut at_period: impl FnMut(usize)) {
    let mut probe = Probe::with_range(NS, TimeMode::Lockstep, DiscoveryRange::Subnet);
    probe.wait_for_plant(Duration::from_secs(60));
    let rec = probe.drive(
        PERIODS,
        |k| {
            at_period(k);
            step(k)
        },
        Duration::from_secs(180),
    );
    let mut setup = reference_setup();
    setup.plant.mechanics = Mechanics::Rigid;
    setup.plant.load = LoadCondition::Free;
    setup.torque.mode = limbact_control::TorqueMode::Mb;
    setup.position.mode = limbact_control::PositionMode::MbCascade;
    let expected = in_process(&setup, LoopKind::Position, PERIODS, step);
    // the robot host's processes are not children of this one: their logs come with a failure
    // from the parent; the graph here is empty
    assert_bit_identical(&rec, &expected, &Graph::new("lab"));
    let q_final = rec.joints.last().expect("recorded").position[1];
    assert!(
        (q_final - 0.05).abs() < 0.05 * 0.05,
        "q_load after 0.8 s = {q_final}"
    );
}

#[test]
fn lockstep_cascade_across_two_hosts_equals_the_in_process_loop_bit_for_bit() {
    let _serial = serial();
    if with_robot_host(
        "lockstep_cascade_across_two_hosts_equals_the_in_process_loop_bit_for_bit",
        &robot_pc(),
    ) {
        drive_from_the_lab(|_| {});
    }
}

/// The cable pulled for 2 s from period 300 on (by a second thread, while the probe goes on
/// sending into the dead link): the lockstep run waits, reliable DDS resends what was lost once
/// the cable is back, and the numbers are the same bit for bit.
#[test]
fn lockstep_across_two_hosts_survives_the_cable_pulled_for_2_s_bit_for_bit() {
    let _serial = serial();
    if with_robot_host(
        "lockstep_across_two_hosts_survives_the_cable_pulled_for_2_s_bit_for_bit",
        &robot_pc(),
    ) {
        let mut cable: Option<std::thread::JoinHandle<Result<Duration, String>>> = None;
        let start = Instant::now();
        drive_from_the_lab(|k| {
            if k == 300 {
                set_lab_link(false).expect("cable down");
                cable = Some(std::thread::spawn(|| {
                    let down = Instant::now();
                    std::thread::sleep(Duration::from_secs(2));
                    set_lab_link(true)?;
                    Ok(down.elapsed())
                }));
            }
        });
        let down = cable
            .expect("the cable was never pulled")
            .join()
            .expect("cable thread")
            .expect("cable up again");
        assert!(down >= Duration::from_secs(2), "cable down for {down:?}");
        println!(
            "cable down for {down:?}; discovery and the 800 periods took {:?}",
            start.elapsed()
        );
    }
}

/// 1 % of the packets lost in each direction (nftables; this kernel has no `netem`, so the 2 ms
/// delay of the issue is not added, decision 0025): reliable DDS resends, the run is slower and
/// the same bit for bit.
#[test]
fn lockstep_across_two_hosts_over_a_link_losing_1_percent_equals_the_in_process_loop() {
    let _serial = serial();
    match with_robot_host_over(
        "lockstep_across_two_hosts_over_a_link_losing_1_percent_equals_the_in_process_loop",
        &robot_pc(),
        1,
    ) {
        None => drive_from_the_lab(|_| {}),
        Some((to_robot, to_lab)) => {
            println!(
                "packets dropped: {to_robot} towards the robot host, {to_lab} towards the lab host"
            );
            assert!(
                to_robot > 0 && to_lab > 0,
                "the link lost nothing ({to_robot}, {to_lab}): the loss rules did not apply"
            );
        }
    }
}
