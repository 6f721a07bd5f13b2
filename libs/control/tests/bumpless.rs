//! A mode switch is bumpless: the first output of the new loop equals the last output of the old
//! one (the README's promise), and the new loop goes on integrating from there.

use limbact_control::{
    JointFeedback, PositionCommand, PositionController, PositionControllerParams, PositionMode,
    TorqueController, TorqueControllerParams, TorqueMode,
};

fn feedback() -> JointFeedback {
    JointFeedback {
        q_act_rad: 0.1,
        qd_act_rad_s: 0.2,
        q_load_rad: 0.05,
        qd_load_rad_s: 0.1,
        chamber_pressure_a_pa: 3.8e6,
        chamber_pressure_b_pa: 3.2e6,
        torque_spring_nm: 2.0,
    }
}

fn switch_torque(c: &mut TorqueController, mode: TorqueMode) {
    let mut p = c.params().clone();
    p.mode = mode;
    c.set_params(p).unwrap();
}

#[test]
fn a_torque_mode_switch_keeps_the_valve_command() {
    let fb = feedback();
    let mut c = TorqueController::new(TorqueControllerParams {
        mode: TorqueMode::SehaPi,
        ..TorqueControllerParams::default()
    })
    .unwrap();
    let mut u = 0.0;
    for _ in 0..50 {
        u = c.update(8.0, 0.0, &fb).0;
    }
    for mode in [
        TorqueMode::Mb,
        TorqueMode::MbFeedforward,
        TorqueMode::SehaPi,
        TorqueMode::Mb,
    ] {
        switch_torque(&mut c, mode);
        let (first, _) = c.update(8.0, 0.0, &fb);
        println!("{mode:?}: last {u:.9} V, first after the switch {first:.9} V");
        assert!(
            (first - u).abs() < 1e-9 * u.abs().max(1.0),
            "{mode:?}: jump of {} V",
            first - u
        );
        // and it goes on from there: the next samples move by the loop's own dynamics, not a jump
        let (second, _) = c.update(8.0, 0.0, &fb);
        assert!((second - first).abs() < 0.5, "{mode:?}: {first} → {second}");
        u = second;
        for _ in 0..20 {
            u = c.update(8.0, 0.0, &fb).0;
        }
    }
    // a reset clears the preset: the next output is the loop's own from a zero integrator
    switch_torque(&mut c, TorqueMode::SehaPi);
    c.reset();
    let (after_reset, st) = c.update(8.0, 0.0, &fb);
    assert_eq!(st.i_term, 0.0);
    assert_eq!(after_reset, st.p_term);
}

fn switch_position(c: &mut PositionController, mode: PositionMode) {
    let mut p = c.params().clone();
    p.mode = mode;
    c.set_params(p).unwrap();
}

fn torque_of(c: PositionCommand) -> f64 {
    match c {
        PositionCommand::Torque { torque_nm, .. } => torque_nm,
        PositionCommand::Valve { u_v } => panic!("valve command {u_v} V from a cascade"),
    }
}

#[test]
fn a_position_mode_switch_between_torque_outputs_keeps_the_torque_reference() {
    let fb = feedback();
    let mut c = PositionController::new(PositionControllerParams {
        mode: PositionMode::MbCascade,
        ..PositionControllerParams::default()
    })
    .unwrap();
    let mut t = 0.0;
    for _ in 0..50 {
        t = torque_of(c.update(0.08, &fb).0);
    }
    for mode in [
        PositionMode::SehaCascade,
        PositionMode::MbTrajectory,
        PositionMode::MbCascade,
    ] {
        switch_position(&mut c, mode);
        let first = torque_of(c.update(0.08, &fb).0);
        println!("{mode:?}: last {t:.9} N·m, first after the switch {first:.9} N·m");
        assert!(
            (first - t).abs() < 1e-9 * t.abs().max(1.0),
            "{mode:?}: jump of {} N·m",
            first - t
        );
        for _ in 0..20 {
            t = torque_of(c.update(0.08, &fb).0);
        }
    }
}
