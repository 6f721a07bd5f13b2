//! The 1 kHz process-data cycle on its own thread, and what it shares with the node loop.

use crate::bus::Bus;
use crate::core::{DriverCore, Reading};
use anyhow::Context as _;
use limbact_msgs::builtin_interfaces::Time;
use limbact_node::shutdown::Stop;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// What the cycle thread hands to the node loop each cycle.
pub struct CycleSample {
    pub stamp: Time,
    pub reading: Reading,
    pub u_v: f64,
}

/// Shared between the node loop (commands, e-stop, lifecycle) and the cycle thread.
pub struct Shared {
    pub core: DriverCore,
    pub bus: Option<Bus>,
    /// the lifecycle state the cycle thread acts on
    pub state: u8,
    pub stats: CycleStats,
    pub last_bus_error: String,
    pub fault_cycle: Option<u64>,
}

#[derive(Default)]
pub struct CycleStats {
    pub round_trips_us: Vec<f64>,
    pub cycle_times_us: Vec<f64>,
    pub overruns: u64,
}

pub fn percentile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

pub fn now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

pub fn time_of(ns: u64) -> Time {
    Time {
        sec: (ns / 1_000_000_000) as i32,
        nanosec: (ns % 1_000_000_000) as u32,
    }
}

/// The 1 kHz cycle: outputs from the guard, one process-data exchange, inputs decoded, the
/// exchange judged; runs on its own thread at the node's real-time priority.
pub fn spawn_cycle(
    shared: Arc<Mutex<Shared>>,
    period: Duration,
    deadline: Duration,
    tx: tokio::sync::mpsc::UnboundedSender<CycleSample>,
    stop: Stop,
) -> anyhow::Result<()> {
    std::thread::Builder::new()
        .name("joint_driver-cycle".into())
        .spawn(move || {
            let mut next = Instant::now() + period;
            let mut last_start: Option<Instant> = None;
            let mut reading = Reading::default();
            let period_ns = period.as_nanos() as u64;
            let mut last_command_ns: Option<u64> = None;
            loop {
                let now = Instant::now();
                if next > now {
                    std::thread::sleep(next - now);
                }
                next += period;
                let now = Instant::now();
                if now > next {
                    let behind = (now - next).as_nanos() / period.as_nanos().max(1) + 1;
                    next += period * behind as u32;
                }
                let start = Instant::now();
                let Ok(mut guard) = shared.lock() else { return };
                let sh = &mut *guard;
                if let Some(t) = last_start {
                    sh.stats.cycle_times_us.push((start - t).as_secs_f64() * 1e6);
                    if start - t > period * 2 {
                        sh.stats.overruns += 1;
                    }
                }
                last_start = Some(start);
                let Some(bus) = sh.bus.as_mut() else {
                    if stop.now().is_some() {
                        return; // no bus to leave
                    }
                    last_command_ns = None;
                    continue;
                };
                let t_ns = now_ns();
                // a cycle more than 1.5 periods after the previous one: the driver itself did not
                // run (a stall of the host), so no state went out that a controller could have
                // answered; that time does not age the command (decision 0010, "own stalls")
                if let Some(prev) = last_command_ns.replace(t_ns) {
                    let scheduled = prev + period_ns;
                    if t_ns > scheduled + period_ns / 2 {
                        sh.core.guard.own_stall(scheduled, t_ns);
                    }
                }
                let out = sh.core.command(&reading, &mut bus.outputs, t_ns);
                let x = bus.exchange(deadline);
                if let Ok(e) = &x {
                    sh.stats.round_trips_us.push(e.round_trip.as_secs_f64() * 1e6);
                }
                let t_ns = now_ns();
                if sh.core.judge(&x) {
                    sh.fault_cycle = Some(sh.core.counters.cycles);
                    if let Some(f) = &sh.core.bus_fault {
                        sh.last_bus_error = f.to_string();
                        eprintln!(
                            "joint_driver: bus fault at cycle {}: {f}; 0 V and enable off from the next frame",
                            sh.core.counters.cycles
                        );
                    }
                }
                reading = sh.core.decode(&bus.inputs, t_ns);
                let _ = tx.send(CycleSample {
                    stamp: time_of(t_ns),
                    reading,
                    u_v: out.u_v,
                });
                if stop.now().is_some() {
                    // shutdown (SIGINT/SIGTERM): 0 V and enable off first, then leave OP
                    if let Some(b) = sh.bus.take() {
                        sh.core.guard.deactivate();
                        let _ = b.shutdown(deadline, Duration::from_secs(1));
                    }
                    return;
                }
            }
        })
        .context("cannot start the cycle thread")?;
    Ok(())
}
