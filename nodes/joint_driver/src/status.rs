//! The driver's `actuator` status on `/diagnostics`, once a second: the lifecycle and fault state,
//! the cycle's timing over that second and every counter of the bus and the guard.

use crate::cycle::{percentile, Shared};
use limbact_node::lifecycle;
use limbact_ros::diagnostics::{Level, Status};
use std::sync::atomic::Ordering;

/// What the node loop knows that the cycle thread does not.
pub struct LoopView<'a> {
    pub lifecycle_state: u8,
    pub interface: &'a str,
    /// `valve_command` samples that could not be read or had no valid stamp
    pub undecodable: u64,
    pub last_error: &'a str,
    /// the command of the last cycle published
    pub valve_command_v: f64,
    pub scheduling: &'a str,
}

/// The status of the second since the last one: takes the cycle and round-trip times gathered
/// since (their percentiles are of that second only).
pub fn actuator_status(sh: &mut Shared, view: &LoopView) -> Status {
    let mut rtt = std::mem::take(&mut sh.stats.round_trips_us);
    let mut cyc = std::mem::take(&mut sh.stats.cycle_times_us);
    let c = sh.core.counters.clone();
    let g = sh.core.guard.counters();
    let (level, message) = match (
        &sh.core.bus_fault,
        sh.core.guard.latched(),
        view.lifecycle_state,
    ) {
        (Some(f), _, _) => (Level::Error, format!("bus fault latched: {f}")),
        (None, Some(f), _) => (Level::Error, format!("safe state latched: {f}")),
        (None, None, lifecycle::ACTIVE) => (Level::Ok, "armed".to_string()),
        (None, None, s) => (
            Level::Warn,
            format!("{} (safe state)", lifecycle::state_label(s)),
        ),
    };
    Status::new(level, "actuator", message)
        .value(
            "lifecycle_state",
            lifecycle::state_label(view.lifecycle_state),
        )
        .value("interface", view.interface)
        .value("cycles", c.cycles)
        .value(
            "cycle_time_p50_us",
            format!("{:.1}", percentile(&mut cyc, 0.5)),
        )
        .value(
            "cycle_time_p99_us",
            format!("{:.1}", percentile(&mut cyc, 0.99)),
        )
        .value(
            "round_trip_p50_us",
            format!("{:.1}", percentile(&mut rtt, 0.5)),
        )
        .value(
            "round_trip_p99_us",
            format!("{:.1}", percentile(&mut rtt, 0.99)),
        )
        .value("lost_frames", c.lost_frames)
        .value(
            "stray_replies",
            sh.bus
                .as_ref()
                .map_or(0, |b| b.tx_rx.stray.load(Ordering::Relaxed)),
        )
        .value(
            "send_errors",
            sh.bus
                .as_ref()
                .map_or(0, |b| b.tx_rx.send_errors.load(Ordering::Relaxed)),
        )
        .value("working_counter_errors", c.working_counter_errors)
        .value("not_op_cycles", c.not_op_cycles)
        .value("bus_faults", c.bus_faults)
        .value("last_bus_fault", &sh.last_bus_error)
        .value(
            "bus_fault_cycle",
            sh.fault_cycle.map(|x| x.to_string()).unwrap_or_default(),
        )
        .value("loop_overruns", sh.stats.overruns)
        .value(
            "last_fault",
            sh.core
                .guard
                .latched()
                .map(|f| f.to_string())
                .unwrap_or_default(),
        )
        .value("dropped_commands", g.dropped() + view.undecodable)
        .value("own_stalls_excused", g.own_stalls)
        .value("limit_hits", g.limit_hits())
        .value("faults", g.faults)
        .value("valve_command_v", view.valve_command_v)
        .value("last_error", view.last_error)
        .value("scheduling", view.scheduling)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::DriverCore;
    use crate::cycle::CycleStats;
    use limbact_ethercat_layout::BusLayout;
    use limbact_safety::GuardParams;

    fn shared() -> Shared {
        let f = limbact_params::ParamsFile::load(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../params/joint_driver.yaml"
        ))
        .unwrap();
        let layout = BusLayout::from_params_file(&f, "/joint_driver").unwrap();
        Shared {
            core: DriverCore::new(&layout, GuardParams::default(), 0.0, 1e-5).unwrap(),
            bus: None,
            state: lifecycle::UNCONFIGURED,
            stats: CycleStats::default(),
            last_bus_error: String::new(),
            fault_cycle: None,
        }
    }

    fn view(state: u8) -> LoopView<'static> {
        LoopView {
            lifecycle_state: state,
            interface: "ecm",
            undecodable: 2,
            last_error: "valve_command with an invalid stamp",
            valve_command_v: 1.5,
            scheduling: "SCHED_OTHER",
        }
    }

    fn value(s: &Status, key: &str) -> String {
        let m = s.clone().into_msg();
        m.values
            .iter()
            .find(|kv| kv.key == key)
            .map(|kv| kv.value.clone())
            .unwrap_or_else(|| panic!("no {key} in {m:?}"))
    }

    #[test]
    fn an_unarmed_driver_warns_and_a_second_is_counted_once() {
        let mut sh = shared();
        sh.stats.cycle_times_us = vec![1000.0, 1010.0, 990.0];
        let s = actuator_status(&mut sh, &view(lifecycle::INACTIVE));
        let m = s.clone().into_msg();
        assert_eq!(m.level, Level::Warn.code());
        assert!(m.message.ends_with("(safe state)"), "{}", m.message);
        assert_eq!(value(&s, "cycle_time_p50_us"), "1000.0");
        assert_eq!(value(&s, "round_trip_p50_us"), "NaN");
        assert_eq!(value(&s, "dropped_commands"), "2");
        assert_eq!(value(&s, "valve_command_v"), "1.5");
        assert_eq!(value(&s, "interface"), "ecm");
        // the second's samples were taken: the next status has none
        assert!(sh.stats.cycle_times_us.is_empty());
        let next = actuator_status(&mut sh, &view(lifecycle::INACTIVE));
        assert_eq!(value(&next, "cycle_time_p50_us"), "NaN");
    }

    #[test]
    fn an_active_driver_is_armed_until_a_bus_fault_latches() {
        let mut sh = shared();
        sh.core.guard.activate(1_000_000).unwrap();
        let s = actuator_status(&mut sh, &view(lifecycle::ACTIVE));
        assert_eq!(s.clone().into_msg().level, Level::Ok.code());
        assert_eq!(s.into_msg().message, "armed");
        sh.core.bus_fault = Some(crate::core::BusFault::WorkingCounter {
            expected: 3,
            got: 1,
        });
        let s = actuator_status(&mut sh, &view(lifecycle::ACTIVE)).into_msg();
        assert_eq!(s.level, Level::Error.code());
        assert!(
            s.message.starts_with("bus fault latched: "),
            "{}",
            s.message
        );
    }
}
