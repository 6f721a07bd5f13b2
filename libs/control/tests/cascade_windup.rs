//! Anti-windup across the cascade: the position PID sees the inner torque loop's saturation.

use limbact_control::{
    JointFeedback, PositionCommand, PositionController, PositionControllerParams, PositionMode,
};

/// The position PID of `mode` against a joint that does not move because the inner torque loop is
/// saturated (it reports +1 every sample when `report`): its i term after 2 s.
fn i_term_after_a_long_saturation(mode: PositionMode, report: bool) -> f64 {
    let mut pos = PositionController::new(PositionControllerParams {
        mode,
        ..PositionControllerParams::default()
    })
    .unwrap();
    let fb = JointFeedback::default();
    let mut i_term = 0.0;
    for _ in 0..2000 {
        let (cmd, st) = pos.update(0.02, &fb);
        assert!(matches!(cmd, PositionCommand::Torque { .. }));
        if report {
            pos.hold_against_inner_saturation(1.0);
        }
        i_term = st.i_term;
    }
    i_term
}

#[test]
fn the_position_integrator_does_not_wind_up_behind_a_saturated_torque_loop() {
    for mode in [
        PositionMode::MbCascade,
        PositionMode::MbTrajectory,
        PositionMode::SehaCascade,
    ] {
        let wound = i_term_after_a_long_saturation(mode, false);
        let held = i_term_after_a_long_saturation(mode, true);
        println!("{mode:?}: i term after 2 s behind a saturated torque loop: {wound:.3} N·m without the report, {held:.3} N·m with it");
        if mode == PositionMode::SehaCascade {
            // i = 0 in the shipped gains: nothing to wind up either way
            assert_eq!((wound, held), (0.0, 0.0));
            continue;
        }
        assert!(wound > 5.0, "{mode:?}: {wound}");
        assert!(held.abs() < 1e-9, "{mode:?}: {held}");
    }
    // a report against the other direction does not hold an integrator that unwinds
    let mut pos = PositionController::new(PositionControllerParams::default()).unwrap();
    let fb = JointFeedback::default();
    let mut i_term = 0.0;
    for _ in 0..100 {
        i_term = pos.update(0.02, &fb).1.i_term;
        pos.hold_against_inner_saturation(-1.0);
    }
    assert!(i_term > 0.0, "{i_term}");
}
