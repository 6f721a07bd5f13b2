//! Emulated EtherCAT segment of the reference rig (issue 14, docs/decisions/0009): the SubDevices
//! of a `BusLayout` (Beckhoff identities and PDO layouts from `params/joint_driver.yaml`) answer
//! a MainDevice's frames on a raw socket, with the hydraulic plant behind the terminals running on
//! the emulator's clock.
//!
//! - [`segment::Segment::handle_frame`] takes one Ethernet frame and returns the frame that comes
//!   back (no socket: the unit tests feed it frames);
//! - [`esc::Esc`] is one SubDevice (registers, SII, AL states, FMMU, SM watchdog);
//! - [`rig::Rig`] is the plant behind the terminals;
//! - [`run`] ties them to a raw socket ([`limbact_raw_socket::RawSocket`], `limbact-sim ethercat
//!   --interface IF`).

pub mod esc;
pub mod rig;
pub mod segment;
pub mod sii;

use limbact_ethercat_layout::{BusLayout, LayoutError};
use limbact_hydraulics::{PlantError, PlantParams};
use std::io::Write;
use std::sync::mpsc::{Receiver, TryRecvError};
use std::time::{Duration, Instant};

/// What stops the emulator, naming where.
#[derive(Debug, thiserror::Error)]
pub enum EmulatorError {
    #[error("opening a raw socket on {interface}: {source}")]
    Socket {
        interface: String,
        source: std::io::Error,
    },
    #[error("sending on {interface}: {source}")]
    Send {
        interface: String,
        source: std::io::Error,
    },
    #[error("bus layout: {0}")]
    Layout(#[from] LayoutError),
    #[error("the rig needs signal {0}")]
    MissingSignal(&'static str),
    #[error("plant: {0}")]
    Plant(#[from] PlantError),
}

/// A fault command the emulator does not understand.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("'{line}': {problem} (drop N, drop-every N, silent, answer, leave-op SLOT, corrupt-wkc N, reset, status, quit)")]
pub struct ControlError {
    pub line: String,
    pub problem: &'static str,
}

/// A command to the running emulator (one line on its stdin).
#[derive(Debug, Clone, PartialEq)]
pub enum Control {
    /// drop the next N frames
    Drop(u64),
    /// drop every Nth frame from now on (0 = stop)
    DropEvery(u64),
    /// stop answering / answer again
    Silent(bool),
    /// the SubDevice at this slot (name or position) leaves OP
    LeaveOp(String),
    /// corrupt the working counter of the next N process-data datagrams
    CorruptWkc(u64),
    /// the plant back to its initial state
    Reset,
    /// print a status line
    Status,
    Quit,
}

impl Control {
    pub fn parse(line: &str) -> Result<Self, ControlError> {
        let w: Vec<&str> = line.split_whitespace().collect();
        let err = |problem| ControlError {
            line: line.to_string(),
            problem,
        };
        let n = |i: usize| -> Result<u64, ControlError> {
            w.get(i)
                .ok_or_else(|| err("a number is missing"))?
                .parse()
                .map_err(|_| err("not a number"))
        };
        Ok(match w.first().copied() {
            Some("drop") => Self::Drop(n(1)?),
            Some("drop-every") => Self::DropEvery(n(1)?),
            Some("silent") => Self::Silent(true),
            Some("answer") => Self::Silent(false),
            Some("leave-op") => {
                Self::LeaveOp(w.get(1).ok_or_else(|| err("which slot?"))?.to_string())
            }
            Some("corrupt-wkc") => Self::CorruptWkc(n(1)?),
            Some("reset") => Self::Reset,
            Some("status") => Self::Status,
            Some("quit") => Self::Quit,
            _ => return Err(err("unknown command")),
        })
    }
}

pub struct EmulatorConfig {
    pub interface: String,
    pub bus: BusLayout,
    pub plant: PlantParams,
    /// plant period on the emulator's clock
    pub period_s: f64,
    pub faults: segment::Faults,
}

/// Runs the emulator until `Quit` or an I/O error. Events go to `log` (one line each, `t=` seconds
/// of the emulator's clock first).
pub fn run(
    cfg: EmulatorConfig,
    control: Receiver<Control>,
    log: &mut dyn Write,
) -> Result<(), EmulatorError> {
    let sock = limbact_raw_socket::RawSocket::open(&cfg.interface, segment::ETHERTYPE_ECAT)
        .map_err(|source| EmulatorError::Socket {
            interface: cfg.interface.clone(),
            source,
        })?;
    let mut seg = segment::Segment::new(&cfg.bus);
    seg.faults = cfg.faults.clone();
    let mut rig = rig::Rig::new(&cfg.bus, cfg.plant.clone(), cfg.period_s)?;
    let period = Duration::from_secs_f64(cfg.period_s);
    let start = Instant::now();
    let mut steps: u64 = 0;
    let mut lagged: u64 = 0;
    let mut buf = vec![0u8; 2048];
    let mut was_enabled = false;
    let mut was_nonzero = false;
    let mut left_op: Option<String> = None;
    // the enable output as the last frame left it (the plant reads it at its next period)
    let mut frame_enable = false;
    let _ = writeln!(
        log,
        "t=0.000000 emulating {} SubDevices on {}: {}",
        seg.escs.len(),
        cfg.interface,
        cfg.bus
            .slots
            .iter()
            .map(|s| format!("{} {} ({})", s.position, s.device_name, s.name))
            .collect::<Vec<_>>()
            .join(", ")
    );
    loop {
        let now = start.elapsed();
        let due = (now.as_nanos() / period.as_nanos()) as u64;
        if due > steps + 100 {
            lagged += due - steps - 1;
            steps = due - 1;
        }
        // after a stall of this process the plant catches up at most 2 periods between two
        // looks at the socket: a frame waiting meanwhile is answered within 2 plant steps, as
        // a terminal answers at once whatever the process behind it does
        let mut catch_up = 2;
        while steps < due && catch_up > 0 {
            catch_up -= 1;
            rig.step(&mut seg)?;
            steps += 1;
            let s = rig.last;
            if s.enabled != was_enabled || (s.valve_v != 0.0) != was_nonzero {
                let _ = writeln!(
                    log,
                    "t={:.6} valve {:.3} V (command {:.3} V, enable {})",
                    now.as_secs_f64(),
                    s.valve_v,
                    s.commanded_v,
                    if s.enabled { "on" } else { "off" }
                );
                was_enabled = s.enabled;
                was_nonzero = s.valve_v != 0.0;
            }
        }
        seg.tick(now);
        for esc in &mut seg.escs {
            for ev in esc.events.drain(..) {
                let _ = writeln!(
                    log,
                    "t={:.6} slot {} {}: {}",
                    now.as_secs_f64(),
                    esc.slot.position,
                    esc.slot.name,
                    match ev {
                        esc::Event::State { from, to } => format!("{} -> {}", from.name(), to.name()),
                        esc::Event::Refused {
                            state,
                            requested,
                            code,
                        } => format!(
                            "refused request {requested:#x} in {}: AL status code {code:#06x}",
                            state.name()
                        ),
                        esc::Event::WatchdogExpired { since_last_write } => format!(
                            "SM watchdog expired {:.1} ms after the last output write: outputs 0, SAFE-OP, code 0x001b",
                            since_last_write.as_secs_f64() * 1e3
                        ),
                    }
                );
            }
        }
        loop {
            match control.try_recv() {
                Ok(Control::Quit) => return Ok(()),
                Ok(c) => {
                    if let Control::LeaveOp(slot) = &c {
                        left_op = Some(slot.clone());
                    }
                    apply(&mut seg, &mut rig, &c, now, lagged, log)
                }
                Err(TryRecvError::Empty) | Err(TryRecvError::Disconnected) => break,
            }
        }
        let next = Duration::from_nanos(period.as_nanos() as u64 * (steps + 1));
        let wait = next
            .saturating_sub(start.elapsed())
            .min(Duration::from_millis(1));
        match sock.recv(&mut buf, wait) {
            Ok(Some(received)) => {
                if received.is_outgoing() {
                    continue;
                }
                let n = received.len;
                let dropped = seg.stats.dropped;
                let corrupt = seg.faults.corrupt_wkc_next;
                let answer = seg.handle_frame(&buf[..n], start.elapsed());
                // the frames a fault hits, on the emulator's clock (the tests time the driver's
                // answer from these)
                let t = start.elapsed().as_secs_f64();
                if seg.stats.dropped > dropped {
                    let _ = writeln!(log, "t={t:.6} frame {} dropped", seg.stats.frames);
                }
                if seg.faults.corrupt_wkc_next < corrupt {
                    let _ = writeln!(
                        log,
                        "t={t:.6} frame {}: working counter corrupted",
                        seg.stats.frames
                    );
                }
                if let (Ok(_), Some(slot)) = (&answer, left_op.take()) {
                    let _ = writeln!(
                        log,
                        "t={t:.6} frame {}: first frame answered since {slot} left OP",
                        seg.stats.frames
                    );
                }
                let (_, enabled) = rig.outputs(&seg);
                if enabled != frame_enable {
                    frame_enable = enabled;
                    let _ = writeln!(
                        log,
                        "t={t:.6} frame {}: outputs enable {}",
                        seg.stats.frames,
                        if enabled { "on" } else { "off" }
                    );
                }
                if let Ok(reply) = answer {
                    match sock.send(&reply) {
                        Ok(_) => {}
                        // the link is down (a test's `ip link set … down`) or its queue full: the
                        // reply is lost on the wire, as a real segment would lose it
                        Err(e)
                            if matches!(e.raw_os_error(), Some(libc::ENOBUFS | libc::ENETDOWN)) =>
                        {
                            let _ = writeln!(
                                log,
                                "t={:.6} frame {}: reply lost: {e}",
                                start.elapsed().as_secs_f64(),
                                seg.stats.frames
                            );
                        }
                        Err(source) => {
                            return Err(EmulatorError::Send {
                                interface: cfg.interface.clone(),
                                source,
                            })
                        }
                    }
                }
            }
            Ok(None) => {}
            Err(e) => {
                let _ = writeln!(
                    log,
                    "t={:.6} receive error: {e}",
                    start.elapsed().as_secs_f64()
                );
                std::thread::sleep(Duration::from_millis(1));
            }
        }
    }
}

fn apply(
    seg: &mut segment::Segment,
    rig: &mut rig::Rig,
    c: &Control,
    now: Duration,
    lagged: u64,
    log: &mut dyn Write,
) {
    match c {
        Control::Drop(n) => seg.faults.drop_next += n,
        Control::DropEvery(n) => seg.faults.drop_every = *n,
        Control::Silent(s) => seg.faults.silent = *s,
        Control::CorruptWkc(n) => seg.faults.corrupt_wkc_next += n,
        Control::LeaveOp(which) => {
            let found = seg
                .escs
                .iter_mut()
                .find(|e| e.slot.name == *which || e.slot.position.to_string() == *which);
            match found {
                Some(e) => e.force_out_of_op(),
                None => {
                    let _ = writeln!(log, "t={:.6} no slot '{which}'", now.as_secs_f64());
                }
            }
        }
        Control::Reset => rig.plant.reset(),
        Control::Status | Control::Quit => {}
    }
    let _ = writeln!(
        log,
        "t={:.6} {:?}: frames {} answered {} dropped {} malformed {}, plant periods lagged {}, states [{}]",
        now.as_secs_f64(),
        c,
        seg.stats.frames,
        seg.stats.answered,
        seg.stats.dropped,
        seg.stats.malformed,
        lagged,
        seg.escs
            .iter()
            .map(|e| e.state().name())
            .collect::<Vec<_>>()
            .join(" ")
    );
}

#[cfg(test)]
mod tests;
