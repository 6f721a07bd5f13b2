use super::*;
use limbact_control::PositionMode;
use limbact_experiments::reference::{LinearChirp, Reference, Step};
use limbact_experiments::ControllerFamily;

const T: u64 = 1_000_000; // 1 ms

fn chirp_plan(id: &str, periods: usize) -> RunPlan {
    RunPlan {
        spec: ExperimentSpec {
            id: id.into(),
            loop_kind: LoopKind::Torque,
            controller: ControllerFamily::Mb,
            amplitude: 5.0,
            reference: Reference::Chirp(LinearChirp {
                amplitude: 5.0,
                start_frequency_hz: 1.0,
                end_frequency_hz: 10.0,
                duration_s: periods as f64 * 1e-3,
            }),
            duration_s: periods as f64 * 1e-3,
            bode_frequencies_hz: vec![],
            position_mode: PositionMode::MbCascade,
        },
        periods,
        settings: NodeSettings {
            mechanics: "rigid".into(),
            load: "blocked".into(),
            torque_mode: "mb".into(),
            position_mode: "mb_cascade".into(),
        },
    }
}

fn step_plan(id: &str, periods: usize) -> RunPlan {
    let mut p = chirp_plan(id, periods);
    p.spec.loop_kind = LoopKind::Position;
    p.spec.reference = Reference::Step(Step {
        amplitude: 0.01,
        start_s: 0.002,
    });
    p.settings.load = "free".into();
    p
}

fn core(pacing: Pacing, send_ahead: bool, plans: Vec<RunPlan>) -> ScenarioCore {
    ScenarioCore::new(
        ScenarioConfig {
            pacing,
            period_ns: T,
            stall_timeout: Duration::from_secs(30),
            send_ahead,
        },
        plans,
    )
}

/// Prepares the next run as a shell would, with `old` the plant stamps queued before the reset.
fn prepare(c: &mut ScenarioCore, old: &[StampNs], now: Instant) -> Vec<Prepare> {
    let (_, steps) = c.start().expect("a run is planned");
    for s in &steps {
        if matches!(s, Prepare::DropOldState | Prepare::Settle(_)) {
            c.drained(s, vec![(Recorded::JointStates, old.to_vec())]);
        }
    }
    c.begin(now).unwrap();
    steps
}

/// Records every topic a torque run in lockstep carries for the period stamped `s`.
fn record_period(c: &mut ScenarioCore, s: StampNs) {
    for t in [
        Recorded::ChamberA,
        Recorded::ChamberB,
        Recorded::Supply,
        Recorded::Hydraulic,
        Recorded::Valve,
        Recorded::TorqueState,
    ] {
        c.recorded(t, s);
    }
}

#[test]
fn preparing_sets_the_nodes_drops_the_old_state_then_resets_controllers_before_the_plant() {
    let mut c = core(Pacing::Lockstep, true, vec![chirp_plan("T-MB-5", 3)]);
    let steps = prepare(&mut c, &[], Instant::now());
    let names: Vec<String> = steps
        .iter()
        .map(|s| match s {
            Prepare::SetParameters(p) => format!("set {}", p.node),
            Prepare::DropOldState => "drop".into(),
            Prepare::Reset(n) => format!("reset {n}"),
            Prepare::Settle(_) => "settle".into(),
        })
        .collect();
    assert_eq!(
        names,
        [
            "set plant_sim",
            "set torque_controller",
            "set position_controller",
            "drop",
            "reset torque_controller",
            "reset position_controller",
            "reset plant_sim"
        ]
    );
    assert_eq!(
        steps[0],
        Prepare::SetParameters(ParameterSet {
            node: PLANT,
            values: vec![("mechanics", "rigid".into()), ("load", "blocked".into())]
        })
    );
    // realtime lets the reset settle and drops again
    let mut rt = core(Pacing::Realtime, true, vec![chirp_plan("T-MB-5", 3)]);
    let steps = prepare(&mut rt, &[], Instant::now());
    assert_eq!(steps.last(), Some(&Prepare::Settle(SETTLE_AFTER_RESET)));
}

#[test]
fn states_from_before_the_reset_are_not_periods_of_the_run() {
    let mut c = core(Pacing::Lockstep, false, vec![chirp_plan("T-MB-5", 3)]);
    let now = Instant::now();
    // the old run's state up to 40 ms was queued and dropped: the floor
    prepare(&mut c, &[38 * T, 40 * T], now);
    // a late copy of the old state (re-published) is not a period of this run
    let seen = c.joint_state(40 * T, now).unwrap();
    assert_eq!(seen, StateSeen::ignored());
    // the fresh state after the reset (the plant moves to the next period) is period 0
    let seen = c.joint_state(41 * T, now).unwrap();
    assert!(seen.record);
    assert_eq!(seen.references.len(), 1);
    assert_eq!(
        (seen.references[0].k, seen.references[0].stamp_ns),
        (0, 41 * T)
    );
    assert_eq!(c.stamps(), &[41 * T]);
}

#[test]
fn lockstep_sends_the_next_periods_reference_with_this_ones() {
    let mut c = core(Pacing::Lockstep, true, vec![chirp_plan("T-MB-5", 3)]);
    let now = Instant::now();
    prepare(&mut c, &[], now);
    // period 0: its own reference (not known ahead, the run just started) and period 1's
    let r = c.joint_state(10 * T, now).unwrap().references;
    let ks: Vec<(usize, StampNs)> = r.iter().map(|r| (r.k, r.stamp_ns)).collect();
    assert_eq!(ks, [(0, 10 * T), (1, 11 * T)]);
    // period 1: only period 2's (1's went ahead)
    let r = c.joint_state(11 * T, now).unwrap().references;
    assert_eq!(r.iter().map(|r| r.k).collect::<Vec<_>>(), [2]);
    assert_eq!(r[0].stamp_ns, 12 * T);
    // period 2 is the last: nothing beyond the run is sent
    let r = c.joint_state(12 * T, now).unwrap().references;
    assert!(r.is_empty(), "{r:?}");
    // every reference is the value at t_k = k·T, bit for bit
    let plan = chirp_plan("T-MB-5", 3);
    let mut c = core(Pacing::Lockstep, true, vec![plan.clone()]);
    prepare(&mut c, &[], now);
    let r = c.joint_state(0, now).unwrap().references;
    let t1 = 1.0 * T as f64 * 1e-9;
    assert_eq!(
        r[1].value.to_bits(),
        plan.spec.reference.value(t1).to_bits()
    );
    assert_eq!(r[1].rate.to_bits(), plan.spec.reference.rate(t1).to_bits());
}

#[test]
fn without_send_ahead_each_state_gets_its_own_reference() {
    let mut c = core(Pacing::Lockstep, false, vec![chirp_plan("T-MB-5", 3)]);
    let now = Instant::now();
    prepare(&mut c, &[], now);
    for k in 0..3u64 {
        let r = c.joint_state(k * T, now).unwrap().references;
        assert_eq!(
            r.iter().map(|r| r.stamp_ns).collect::<Vec<_>>(),
            [k * T],
            "period {k}"
        );
    }
}

#[test]
fn a_republished_period_gets_its_reference_again_and_nothing_else() {
    let mut c = core(Pacing::Lockstep, true, vec![chirp_plan("T-MB-5", 5)]);
    let now = Instant::now();
    prepare(&mut c, &[], now);
    c.joint_state(0, now).unwrap();
    let first = c.joint_state(T, now).unwrap().references;
    assert_eq!(first[0].k, 2);
    // the plant waits on period 1 and re-publishes it
    let again = c.joint_state(T, now).unwrap();
    assert!(again.record);
    assert_eq!(
        again
            .references
            .iter()
            .map(|r| (r.k, r.stamp_ns))
            .collect::<Vec<_>>(),
        [(1, T)]
    );
    assert_eq!(c.stamps(), &[0, T], "no new period");
}

#[test]
fn a_run_is_complete_when_every_topic_has_each_period_and_not_before() {
    let mut c = core(Pacing::Lockstep, true, vec![chirp_plan("T-MB-5", 2)]);
    let now = Instant::now();
    prepare(&mut c, &[], now);
    c.joint_state(0, now).unwrap();
    record_period(&mut c, 0);
    c.joint_state(T, now).unwrap();
    assert_eq!(
        c.poll(now),
        Ok(RunStatus::Running),
        "the plant did not advance past the run yet"
    );
    // the plant advances past the last period: the run waits for the stragglers of period 1
    assert!(!c.joint_state(2 * T, now).unwrap().record);
    assert_eq!(c.poll(now), Ok(RunStatus::Running));
    let missing = c.missing();
    assert!(
        missing
            .iter()
            .any(|l| l.topic == Recorded::Valve && l.periods == [1]),
        "{missing:?}"
    );
    // topics that carry nothing in this run (the position loop's) are not missing
    assert!(!missing.iter().any(|l| l.topic == Recorded::PositionState));
    record_period(&mut c, T);
    match c.poll(now).unwrap() {
        RunStatus::Complete(out) => {
            assert_eq!(out.stamps, [0, T]);
            assert_eq!(out.samples_lost(), 0);
        }
        s => panic!("{s:?}"),
    }
    // the next poll has no run
    assert_eq!(c.poll(now), Err(ScenarioError::NoRun));
}

#[test]
fn clock_is_counted_but_never_required() {
    let mut c = core(Pacing::Lockstep, false, vec![chirp_plan("T-MB-5", 2)]);
    let now = Instant::now();
    prepare(&mut c, &[], now);
    for k in 0..3 {
        c.joint_state(k * T, now).unwrap();
    }
    record_period(&mut c, 0);
    record_period(&mut c, T);
    c.recorded(Recorded::Clock, 0); // /clock of period 1 lost (best effort)
    assert!(matches!(c.poll(now), Ok(RunStatus::Complete(_))));
}

#[test]
fn lockstep_names_late_samples_then_fails_after_the_stall_timeout() {
    let mut c = core(Pacing::Lockstep, false, vec![chirp_plan("T-MB-5", 2)]);
    let t0 = Instant::now();
    prepare(&mut c, &[], t0);
    for k in 0..3 {
        c.joint_state(k * T, t0).unwrap();
    }
    record_period(&mut c, 0);
    record_period(&mut c, T);
    // supply pressure of period 1 is late
    c.run.as_mut().unwrap().recorded[Recorded::Supply as usize].remove(&T);
    c.take_events();
    let later = t0 + LOCKSTEP_REPAIR_NOTE + Duration::from_millis(1);
    assert_eq!(c.poll(later), Ok(RunStatus::Running));
    match &c.take_events()[..] {
        [Event::SamplesLate { missing, .. }] => {
            assert!(
                missing.contains("supply/pressure lacks 1 of 2 periods: k=1"),
                "{missing}"
            )
        }
        e => panic!("{e:?}"),
    }
    // it arrives: complete, and the late arrival is reported
    c.recorded(Recorded::Supply, T);
    assert!(matches!(c.poll(later), Ok(RunStatus::Complete(_))));
    assert!(matches!(
        &c.take_events()[..],
        [Event::ArrivedLate {
            missing_before: Some(_),
            ..
        }]
    ));
    // the same run where it never arrives fails after the stall timeout, naming it
    let mut c = core(Pacing::Lockstep, false, vec![chirp_plan("T-MB-5", 2)]);
    prepare(&mut c, &[], t0);
    for k in 0..3 {
        c.joint_state(k * T, t0).unwrap();
    }
    record_period(&mut c, 0);
    let err = c.poll(t0 + Duration::from_secs(31)).unwrap_err();
    assert!(
        matches!(&err, ScenarioError::SamplesMissing { missing, .. } if missing.contains("valve_command")),
        "{err}"
    );
}

#[test]
fn realtime_ends_after_the_grace_time_with_the_losses_counted() {
    let mut c = core(Pacing::Realtime, true, vec![chirp_plan("T-MB-5", 3)]);
    let t0 = Instant::now();
    prepare(&mut c, &[], t0);
    // realtime stamps are the plant's, not a grid; nothing is sent ahead
    for s in [1_000_123, 2_000_456, 3_000_001] {
        let r = c.joint_state(s, t0).unwrap().references;
        assert_eq!(r.iter().map(|r| r.stamp_ns).collect::<Vec<_>>(), [s]);
        record_period(&mut c, s);
    }
    // an older state after a newer one is ignored
    assert!(!c.joint_state(2_000_000, t0).unwrap().record);
    // the valve command of the second period was missed
    c.run.as_mut().unwrap().recorded[Recorded::Valve as usize].remove(&2_000_456);
    assert_eq!(c.poll(t0), Ok(RunStatus::Running));
    match c
        .poll(t0 + REALTIME_GRACE + Duration::from_millis(1))
        .unwrap()
    {
        RunStatus::Complete(out) => {
            assert_eq!(out.samples_lost(), 1);
            assert_eq!(out.lost[0].topic, Recorded::Valve);
            assert_eq!(out.lost[0].periods, [1]);
        }
        s => panic!("{s:?}"),
    }
}

#[test]
fn a_stamp_off_the_grid_or_a_skipped_period_is_an_error_and_a_stall_times_out() {
    let mut c = core(Pacing::Lockstep, true, vec![chirp_plan("T-MB-5", 10)]);
    let t0 = Instant::now();
    prepare(&mut c, &[], t0);
    c.joint_state(0, t0).unwrap();
    assert!(matches!(
        c.joint_state(T / 2, t0),
        Err(ScenarioError::OffGrid { .. })
    ));
    assert!(matches!(
        c.joint_state(3 * T, t0),
        Err(ScenarioError::Skipped { from: 1, to: 3, .. })
    ));
    assert_eq!(c.poll(t0 + Duration::from_secs(29)), Ok(RunStatus::Running));
    assert!(matches!(
        c.poll(t0 + Duration::from_secs(31)),
        Err(ScenarioError::Stalled { at: 1, .. })
    ));
}

#[test]
fn runs_follow_the_plan_with_events_and_a_position_run_records_its_own_reference() {
    let mut c = core(
        Pacing::Lockstep,
        true,
        vec![chirp_plan("T-MB-5", 1), step_plan("P-MB-10", 1)],
    );
    assert_eq!(c.total_periods(), 2);
    let now = Instant::now();
    prepare(&mut c, &[], now);
    c.joint_state(0, now).unwrap();
    record_period(&mut c, 0);
    c.joint_state(T, now).unwrap();
    assert!(matches!(c.poll(now), Ok(RunStatus::Complete(o)) if o.index == 0));
    // the second run: the floor is the first run's newest state
    prepare(&mut c, &[T], now);
    let seen = c.joint_state(2 * T, now).unwrap();
    assert_eq!(seen.references[0].kind, LoopKind::Position);
    assert_eq!(seen.references[0].value, 0.0, "the step starts at 2 ms");
    // a position run requires position_reference, which the core records as it sends it
    record_period(&mut c, 2 * T);
    c.joint_state(3 * T, now).unwrap();
    assert!(matches!(c.poll(now), Ok(RunStatus::Complete(o)) if o.index == 1));
    assert!(c.start().is_none(), "the plan is done");
    let events = c.take_events();
    assert_eq!(
        events,
        [
            Event::Started {
                index: 0,
                id: "T-MB-5".into(),
                periods: 1
            },
            Event::Progress { index: 0, done: 1 },
            Event::Started {
                index: 1,
                id: "P-MB-10".into(),
                periods: 1
            },
            Event::Progress { index: 1, done: 1 },
        ]
    );
}

#[test]
fn a_state_before_begin_is_refused() {
    let mut c = core(Pacing::Lockstep, true, vec![chirp_plan("T-MB-5", 1)]);
    assert_eq!(c.joint_state(0, Instant::now()), Err(ScenarioError::NoRun));
    assert_eq!(c.begin(Instant::now()), Err(ScenarioError::NoRun));
}
