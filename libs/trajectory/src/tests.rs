use super::*;

const S: i64 = 1_000_000_000;

fn settings() -> Settings {
    Settings {
        joint: "elbow_load".into(),
        limits: Limits {
            position_max_rad: 1.4,
            velocity_max_rad_s: 10.0,
        },
        constraints: Constraints {
            path: Tolerance::default(),
            goal: Tolerance {
                position_rad: 0.01,
                velocity_rad_s: 0.05,
                acceleration_rad_s2: 0.0,
            },
            goal_time_s: 0.5,
        },
        allow_nonzero_velocity_at_trajectory_end: false,
    }
}

fn point(q: f64, v: Option<f64>, a: Option<f64>, t_ns: i64) -> PointSpec {
    PointSpec {
        positions: vec![q],
        velocities: v.into_iter().collect(),
        accelerations: a.into_iter().collect(),
        time_from_start_ns: t_ns,
    }
}

fn goal(points: Vec<PointSpec>) -> GoalSpec {
    GoalSpec {
        joint_names: vec!["elbow_load".into()],
        points,
        ..Default::default()
    }
}

fn min_jerk() -> GoalSpec {
    goal(vec![point(1.0, Some(0.0), Some(0.0), 2 * S)])
}

fn at(q: f64) -> JointSample {
    JointSample {
        position_rad: q,
        ..Default::default()
    }
}

#[test]
fn one_quintic_point_from_rest_is_the_minimum_jerk_move() {
    let p = plan(&min_jerk(), &settings(), 10 * S, at(0.0)).unwrap();
    for k in 0..=20 {
        let t_ns = 10 * S + k * S / 10;
        let s = (k as f64) / 20.0;
        let expected = 10.0 * s.powi(3) - 15.0 * s.powi(4) + 6.0 * s.powi(5);
        let got = p.sample(t_ns);
        assert!(
            (got.position_rad - expected).abs() < 1e-12,
            "s = {s}: {got:?} vs {expected}"
        );
    }
    // peak speed 1.875·h/T at mid-move
    let mid = p.sample(11 * S);
    assert!((mid.velocity_rad_s - 1.875 / 2.0).abs() < 1e-12);
    assert!(mid.acceleration_rad_s2.abs() < 1e-9);
    assert_eq!(p.sample(20 * S), at(1.0));
}

#[test]
fn cubic_with_velocities_and_linear_with_positions_only() {
    let g = goal(vec![
        point(0.5, Some(0.5), None, S),
        point(1.0, Some(0.0), None, 2 * S),
    ]);
    let p = plan(&g, &settings(), 0, at(0.0)).unwrap();
    let k1 = p.sample(S);
    assert!((k1.position_rad - 0.5).abs() < 1e-12 && (k1.velocity_rad_s - 0.5).abs() < 1e-12);
    let end = p.sample(2 * S);
    assert!((end.position_rad - 1.0).abs() < 1e-12 && end.velocity_rad_s.abs() < 1e-12);
    // cubic: between the knots the velocity is not constant
    assert!((p.sample(S / 2).velocity_rad_s - p.sample(S / 4).velocity_rad_s).abs() > 1e-3);

    let lin = goal(vec![
        point(0.4, None, None, S),
        point(0.2, None, None, 2 * S),
    ]);
    let p = plan(&lin, &settings(), 0, at(0.0)).unwrap();
    let s = p.sample(S / 2);
    assert!((s.position_rad - 0.2).abs() < 1e-12);
    assert!((s.velocity_rad_s - 0.4).abs() < 1e-12);
    assert!((p.sample(3 * S / 2).velocity_rad_s + 0.2).abs() < 1e-12);
}

#[test]
fn goals_are_refused_with_their_error_code_and_reason() {
    let s = settings();
    let mut wrong = min_jerk();
    wrong.joint_names = vec!["shoulder_load".into()];
    let e = plan(&wrong, &s, 0, at(0.0)).unwrap_err();
    assert_eq!(e.code, codes::INVALID_JOINTS);
    assert!(e.reason.contains("shoulder_load"), "{e}");

    let e = plan(&goal(vec![]), &s, 0, at(0.0)).unwrap_err();
    assert_eq!(e.code, codes::INVALID_GOAL);
    assert!(e.reason.contains("no points"));

    let mut old = min_jerk();
    old.stamp_ns = 5 * S;
    let e = plan(&old, &s, 10 * S, at(0.0)).unwrap_err();
    assert_eq!(e.code, codes::OLD_HEADER_TIMESTAMP, "{e}");

    let moving = goal(vec![point(1.0, Some(0.3), None, 2 * S)]);
    let e = plan(&moving, &s, 0, at(0.0)).unwrap_err();
    assert_eq!(e.code, codes::INVALID_GOAL);
    assert!(e
        .reason
        .contains("allow_nonzero_velocity_at_trajectory_end"));
    let mut allowed = s.clone();
    allowed.allow_nonzero_velocity_at_trajectory_end = true;
    assert!(plan(&moving, &allowed, 0, at(0.0)).is_ok());

    let past_stop = goal(vec![point(1.6, None, None, 2 * S)]);
    let e = plan(&past_stop, &s, 0, at(0.0)).unwrap_err();
    assert_eq!(e.code, codes::INVALID_GOAL);
    assert!(e.reason.contains("end stops"), "{e}");

    // 1 rad in 0.1 s, minimum jerk: 18.75 rad/s at mid-move, beyond 10 rad/s
    let fast = goal(vec![point(1.0, Some(0.0), Some(0.0), S / 10)]);
    let e = plan(&fast, &s, 0, at(0.0)).unwrap_err();
    assert!(e.reason.contains("speed limit"), "{e}");

    let unordered = goal(vec![point(0.5, None, None, S), point(0.6, None, None, S)]);
    assert_eq!(
        plan(&unordered, &s, 0, at(0.0)).unwrap_err().code,
        codes::INVALID_GOAL
    );

    let mut bad_tol = min_jerk();
    bad_tol.path_tolerance = vec![ToleranceSpec {
        joint: "elbow_load".into(),
        position: -2.0,
        ..Default::default()
    }];
    assert_eq!(
        plan(&bad_tol, &s, 0, at(0.0)).unwrap_err().code,
        codes::INVALID_GOAL
    );

    let nan = goal(vec![point(f64::NAN, None, None, S)]);
    assert!(plan(&nan, &s, 0, at(0.0))
        .unwrap_err()
        .reason
        .contains("not a number"));
}

#[test]
fn goal_tolerances_override_the_defaults_minus_one_erases() {
    let mut g = min_jerk();
    g.path_tolerance = vec![ToleranceSpec {
        joint: "elbow_load".into(),
        position: 0.05,
        ..Default::default()
    }];
    g.goal_tolerance = vec![ToleranceSpec {
        joint: "elbow_load".into(),
        position: 0.0,
        velocity: -1.0,
        acceleration: 0.0,
    }];
    g.goal_time_tolerance_ns = S;
    let p = plan(&g, &settings(), 0, at(0.0)).unwrap();
    assert_eq!(p.path_tolerance().position_rad, 0.05);
    assert_eq!(p.goal_tolerance().position_rad, 0.01); // 0: the default
    assert_eq!(p.goal_tolerance().velocity_rad_s, 0.0); // -1: not checked
    assert_eq!(p.goal_time_ns, S);
}

#[test]
fn a_path_violation_aborts_and_holds_the_measured_position() {
    let mut g = min_jerk();
    g.path_tolerance = vec![ToleranceSpec {
        joint: "elbow_load".into(),
        position: 0.05,
        ..Default::default()
    }];
    let mut x = Executor::new(settings());
    x.start(&g, 0, at(0.0)).unwrap();
    let ok = x.sample(S / 2, at(0.1)).unwrap();
    assert_eq!(ok.progress, Progress::Running);
    // the joint stuck at 0 while the reference moves on
    let bad = x.sample(S, at(0.0)).unwrap();
    match bad.progress {
        Progress::Aborted(o) => {
            assert_eq!(o.code, codes::PATH_TOLERANCE_VIOLATED);
            assert!(o.reason.contains("position error"), "{}", o.reason);
        }
        other => panic!("{other:?}"),
    }
    let held = x.sample(2 * S, at(0.02)).unwrap();
    assert_eq!(held.desired.position_rad, 0.0);
    assert!(!x.following() && x.owns_reference());
}

#[test]
fn the_goal_succeeds_within_its_tolerance_or_aborts_after_the_goal_time() {
    let mut x = Executor::new(settings());
    x.start(&min_jerk(), 0, at(0.0)).unwrap();
    assert_eq!(x.sample(S, at(0.5)).unwrap().progress, Progress::Running);
    // at the end but 20 mrad short: waits for up to goal_time (0.5 s)
    assert_eq!(
        x.sample(2 * S, at(0.98)).unwrap().progress,
        Progress::Running
    );
    assert_eq!(
        x.sample(2 * S + S / 4, at(0.995)).unwrap().progress,
        Progress::Succeeded
    );
    // then the last point is held
    let h = x.sample(3 * S, at(0.999)).unwrap();
    assert_eq!(h.desired, at(1.0));

    let mut x = Executor::new(settings());
    x.start(&min_jerk(), 0, at(0.0)).unwrap();
    assert_eq!(
        x.sample(2 * S + S / 2, at(0.9)).unwrap().progress,
        Progress::Running
    );
    match x.sample(2 * S + S / 2 + 1, at(0.9)).unwrap().progress {
        Progress::Aborted(o) => assert_eq!(o.code, codes::GOAL_TOLERANCE_VIOLATED),
        other => panic!("{other:?}"),
    }
    // moving too fast at the end is not "reached" either (stopped velocity tolerance)
    let mut x = Executor::new(settings());
    x.start(&min_jerk(), 0, at(0.0)).unwrap();
    let moving = JointSample {
        position_rad: 1.0,
        velocity_rad_s: 0.2,
        acceleration_rad_s2: 0.0,
    };
    assert_eq!(x.sample(2 * S, moving).unwrap().progress, Progress::Running);
}

#[test]
fn a_new_goal_starts_from_the_desired_state_of_the_one_it_replaces() {
    let mut x = Executor::new(settings());
    x.start(&min_jerk(), 0, at(0.0)).unwrap();
    let mid = x.query(S).unwrap();
    x.start(
        &goal(vec![point(0.0, Some(0.0), Some(0.0), 2 * S)]),
        S,
        at(0.3),
    )
    .unwrap();
    // continuous in position and velocity at the switch, not a jump to the measured 0.3 rad
    let s = x.query(S).unwrap();
    assert!((s.position_rad - mid.position_rad).abs() < 1e-12);
    assert!((s.velocity_rad_s - mid.velocity_rad_s).abs() < 1e-12);
    assert_eq!(x.query(3 * S).unwrap(), at(0.0));
}

#[test]
fn a_later_start_holds_until_the_stamp_and_idle_gives_no_reference() {
    let mut x = Executor::new(settings());
    assert!(x.sample(0, at(0.0)).is_none());
    let mut g = min_jerk();
    g.stamp_ns = 5 * S;
    x.start(&g, S, at(0.2)).unwrap();
    assert_eq!(x.query(3 * S).unwrap().position_rad, 0.2);
    assert!((x.query(6 * S).unwrap().position_rad - 0.6).abs() < 1e-12);
    x.release();
    assert!(!x.owns_reference());
}
