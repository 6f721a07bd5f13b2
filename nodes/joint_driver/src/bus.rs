//! The EtherCAT side of the driver: open the interface, scan, compare every SubDevice's identity
//! with the bus layout, bring the group to OP, and exchange process data (ethercrab MainDevice).

use crate::socket::{spawn_tx_rx, TxRx};
use ethercrab::std::ethercat_now;
use ethercrab::subdevice_group::Op;
use ethercrab::{
    DefaultLock, MainDevice, MainDeviceConfig, PduStorage, RetryBehaviour, SubDeviceGroup,
    SubDeviceState, Timeouts,
};
use limbact_ethercat_layout::{BusLayout, Identity};
use std::future::Future;
use std::sync::atomic::Ordering;
use std::sync::{Arc, OnceLock};
use std::task::{Context, Poll, Wake, Waker};
use std::time::{Duration, Instant};

pub const MAX_SUBDEVICES: usize = 16;
pub const MAX_PDI: usize = 256;
const MAX_FRAMES: usize = 16;
const MAX_PDU_DATA: usize = PduStorage::element_size(1100);

static PDU_STORAGE: PduStorage<MAX_FRAMES, MAX_PDU_DATA> = PduStorage::new();
type Shared = (String, &'static MainDevice<'static>, Arc<TxRx>);
static MAIN_DEVICE: OnceLock<Shared> = OnceLock::new();

pub type OpGroup = SubDeviceGroup<MAX_SUBDEVICES, MAX_PDI, DefaultLock, Op>;

/// What a configure refused, or what the bus did wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BusError {
    #[error("opening the interface: {0}")]
    Open(String),
    #[error("scanning the bus: {0}")]
    Scan(String),
    /// a transient failure (a frame lost or a state change late) on every attempt
    #[error("{last} (on scan {attempts}, after {elapsed_s:.1} s in all; the earlier scans failed: {earlier})")]
    Retried {
        attempts: u32,
        elapsed_s: f64,
        last: Box<BusError>,
        earlier: String,
    },
    #[error("{what} did not finish within {budget_s:.1} s")]
    OutOfTime { what: String, budget_s: f64 },
    #[error("the parameters list {expected} SubDevices, the bus has {found}")]
    Count { expected: usize, found: usize },
    #[error("slot {position} ({slot}): expected {expected}, found {found}")]
    Identity {
        position: u16,
        slot: String,
        expected: Identity,
        found: Identity,
    },
    #[error("slot {slot}: {what} image is {found} bytes on the bus, the layout says {expected}")]
    ImageSize {
        slot: String,
        what: &'static str,
        expected: usize,
        found: usize,
    },
    #[error("bringing the bus to OP: {0}")]
    ToOp(String),
    #[error("leaving OP: {0}")]
    Release(String),
}

impl BusError {
    /// A failure a second attempt can cure: a frame lost or late, a state change late (a stall
    /// of the host or a disturbed link), not a bus that differs from the parameters.
    pub fn is_transient(&self) -> bool {
        matches!(
            self,
            BusError::Scan(_) | BusError::ToOp(_) | BusError::OutOfTime { .. }
        )
    }
}

/// How hard configure tries before it refuses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanPolicy {
    /// how long one frame of the scan is waited for before it is sent again
    pub frame_timeout: Duration,
    /// how many times one frame of the scan is sent again before the attempt fails
    pub frame_resends: usize,
    /// whole scans (INIT → OP) tried before configure refuses
    pub attempts: u32,
    /// all attempts together end within this (so that `~/reset` is always answered)
    pub budget: Duration,
}

impl Default for ScanPolicy {
    /// `joint_driver`'s shipped parameters (frame_timeout_s, frame_resends, scan_attempts,
    /// configure_timeout_s).
    fn default() -> Self {
        Self {
            frame_timeout: Duration::from_millis(100),
            frame_resends: 3,
            attempts: 4,
            budget: Duration::from_secs(8),
        }
    }
}

/// Wakes the thread that polls a future.
struct Unpark(std::thread::Thread);

impl Wake for Unpark {
    fn wake(self: Arc<Self>) {
        self.0.unpark();
    }
    fn wake_by_ref(self: &Arc<Self>) {
        self.0.unpark();
    }
}

/// Runs `fut` on this thread until it completes (`Some`) or `deadline` passes (`None`; the future
/// is then dropped, which abandons its frame). Every poll and the drop hold the frame-slot lock
/// of the TX/RX thread (see `socket`). A future that is ready when this thread wakes late (its
/// own stall) counts as in time: it is polled once more before the deadline is looked at.
fn run_until<F: Future>(tx_rx: &TxRx, fut: F, deadline: Instant) -> Option<F::Output> {
    let mut fut = Box::pin(fut);
    let waker = Waker::from(Arc::new(Unpark(std::thread::current())));
    let mut cx = Context::from_waker(&waker);
    let out = loop {
        let polled = {
            let _frames = tx_rx.frames();
            fut.as_mut().poll(&mut cx)
        };
        if let Poll::Ready(v) = polled {
            break Some(v);
        }
        let now = Instant::now();
        if now >= deadline {
            break None;
        }
        std::thread::park_timeout(deadline - now);
    };
    let frames = tx_rx.frames();
    drop(fut);
    drop(frames);
    out
}

/// Why one process-data exchange has no answer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExchangeError {
    /// nothing came back within the cycle's deadline
    #[error("no reply within the {deadline_ms:.2} ms frame deadline{}", if cause.is_empty() { String::new() } else { format!(" ({cause})") })]
    Deadline { deadline_ms: f64, cause: String },
    /// ethercrab refused or failed the exchange
    #[error("{0}")]
    Bus(String),
}

/// The MainDevice of this process on `interface` (one per process: ethercrab's frame storage is
/// split once; a second configure reuses it).
fn main_device(
    interface: &str,
    policy: &ScanPolicy,
) -> Result<(&'static MainDevice<'static>, Arc<TxRx>), BusError> {
    if let Some((iface, md, stats)) = MAIN_DEVICE.get() {
        if iface != interface {
            return Err(BusError::Open(format!(
                "this process already drives {iface}; restart the node to change the interface"
            )));
        }
        return Ok((md, stats.clone()));
    }
    let (tx, rx, pdu_loop) = PDU_STORAGE
        .try_split()
        .map_err(|_| BusError::Open("frame storage already in use".into()))?;
    let stats =
        spawn_tx_rx(interface, tx, rx).map_err(|e| BusError::Open(format!("{interface}: {e}")))?;
    let md = Box::leak(Box::new(MainDevice::new(
        pdu_loop,
        Timeouts {
            pdu: policy.frame_timeout,
            state_transition: Duration::from_secs(5),
            eeprom: Duration::from_millis(100),
            wait_loop_delay: Duration::from_millis(1),
            ..Timeouts::default()
        },
        MainDeviceConfig {
            dc_static_sync_iterations: 0,
            // a frame of the scan and configure not back within `frame_timeout` is sent again
            // (a stall of this host or of the segment must not fail a scan); the cyclic
            // exchange abandons its frame at its deadline (frame_deadline_s, well below
            // `frame_timeout`), so a process-data frame is never sent twice
            retry_behaviour: if policy.frame_resends == 0 {
                RetryBehaviour::None
            } else {
                RetryBehaviour::Count(policy.frame_resends)
            },
        },
    )));
    let _ = MAIN_DEVICE.set((interface.to_string(), md, stats.clone()));
    Ok((md, stats))
}

/// Counts of the process-data exchange.
#[derive(Debug, Clone, Default)]
pub struct Exchange {
    pub working_counter: u16,
    pub round_trip: Duration,
    /// every SubDevice in OP
    pub all_op: bool,
    /// first slot not in OP
    pub not_op: Option<(usize, SubDeviceState)>,
}

pub struct Bus {
    pub md: &'static MainDevice<'static>,
    pub group: OpGroup,
    /// what the TX/RX thread counted (sent, received, stray replies, send errors)
    pub tx_rx: Arc<TxRx>,
    /// scans it took to configure (1 = the first went through)
    pub attempts: u32,
    pub layout: BusLayout,
    pub expected_wkc: u16,
    /// (inputs, outputs) image per slot, as the layout lays them out
    pub inputs: Vec<Vec<u8>>,
    pub outputs: Vec<Vec<u8>>,
}

/// Working counter an LRW must return: 2 per SubDevice with outputs, 1 per SubDevice with inputs.
pub fn expected_working_counter(layout: &BusLayout) -> u16 {
    layout
        .slots
        .iter()
        .map(|s| 2 * u16::from(s.outputs.bits > 0) + u16::from(s.inputs.bits > 0))
        .sum()
}

/// Opens, scans, checks identities and image sizes, goes to OP with all outputs zero. A transient
/// failure (a frame lost beyond its resends, a state change late) starts the scan again, up to
/// `policy.attempts` scans within `policy.budget`; the refusal then names the last failure, the
/// attempts and the earlier failures. A bus that differs from the layout is refused at once.
pub fn configure(
    interface: &str,
    layout: &BusLayout,
    policy: &ScanPolicy,
) -> Result<Bus, BusError> {
    let (md, tx_rx) = main_device(interface, policy)?;
    let started = Instant::now();
    let end = started + policy.budget;
    let mut earlier: Vec<String> = Vec::new();
    let mut attempt = 0;
    loop {
        attempt += 1;
        let r = run_until(&tx_rx, scan(md, tx_rx.clone(), layout), end).unwrap_or_else(|| {
            Err(BusError::OutOfTime {
                what: "the scan".into(),
                budget_s: policy.budget.as_secs_f64(),
            })
        });
        match r {
            Ok(mut bus) => {
                bus.attempts = attempt;
                return Ok(bus);
            }
            Err(e) if e.is_transient() && attempt < policy.attempts && Instant::now() < end => {
                earlier.push(e.to_string());
            }
            Err(e) if attempt == 1 => return Err(e),
            Err(e) => {
                earlier.truncate(3);
                return Err(BusError::Retried {
                    attempts: attempt,
                    elapsed_s: started.elapsed().as_secs_f64(),
                    last: Box::new(e),
                    earlier: earlier.join("; "),
                });
            }
        }
    }
}

/// One scan: INIT, identities, SAFE-OP, image sizes, OP.
async fn scan(
    md: &'static MainDevice<'static>,
    tx_rx: Arc<TxRx>,
    layout: &BusLayout,
) -> Result<Bus, BusError> {
    let group = md
        .init_single_group::<MAX_SUBDEVICES, MAX_PDI>(ethercat_now)
        .await
        .map_err(|e| BusError::Scan(format!("{e:?}")))?;
    if group.len() != layout.slots.len() {
        return Err(BusError::Count {
            expected: layout.slots.len(),
            found: group.len(),
        });
    }
    for (sd, slot) in group.iter(md).zip(&layout.slots) {
        let id = sd.identity();
        let found = Identity {
            vendor_id: id.vendor_id,
            product_id: id.product_id,
            revision: id.revision,
        };
        if !slot.identity.matches(&found) {
            return Err(BusError::Identity {
                position: slot.position,
                slot: slot.name.clone(),
                expected: slot.identity,
                found,
            });
        }
    }
    let group = group
        .into_safe_op(md)
        .await
        .map_err(|e| BusError::ToOp(format!("SAFE-OP: {e:?}")))?;
    for (sd, slot) in group.iter(md).zip(&layout.slots) {
        let io = sd.io_raw();
        let sizes = [
            ("input", slot.inputs.bytes(), io.inputs().len()),
            ("output", slot.outputs.bytes(), io.outputs().len()),
        ];
        if let Some(&(what, expected, found)) = sizes.iter().find(|(_, e, f)| e != f) {
            return Err(BusError::ImageSize {
                slot: slot.name.clone(),
                what,
                expected,
                found,
            });
        }
    }
    // outputs zero while going to OP (a SubDevice applies them from OP on)
    for sd in group.iter(md) {
        sd.outputs_raw_mut().fill(0);
    }
    let group = group
        .into_op(md)
        .await
        .map_err(|e| BusError::ToOp(format!("OP: {e:?}")))?;
    Ok(Bus {
        md,
        group,
        tx_rx,
        attempts: 1,
        inputs: layout
            .slots
            .iter()
            .map(|s| vec![0; s.inputs.bytes()])
            .collect(),
        outputs: layout
            .slots
            .iter()
            .map(|s| vec![0; s.outputs.bytes()])
            .collect(),
        expected_wkc: expected_working_counter(layout),
        layout: layout.clone(),
    })
}

impl Bus {
    /// One process-data exchange: `self.outputs` out, `self.inputs` in. An error = the frame did not
    /// come back within `deadline` (it is then abandoned; a reply after that is counted as stray
    /// by the TX/RX thread) or the exchange failed.
    pub fn exchange(&mut self, deadline: Duration) -> Result<Exchange, ExchangeError> {
        for (sd, out) in self.group.iter(self.md).zip(&self.outputs) {
            sd.outputs_raw_mut().copy_from_slice(out);
        }
        let t0 = Instant::now();
        let send_errors = self.tx_rx.send_errors.load(Ordering::Relaxed);
        // a reply that is in when this thread wakes late (its own stall) counts as in time
        let r = run_until(&self.tx_rx, self.group.tx_rx(self.md), t0 + deadline);
        let r = match r {
            Some(r) => r.map_err(|e| ExchangeError::Bus(format!("{e:?}")))?,
            None => {
                let cause = if self.tx_rx.send_errors.load(Ordering::Relaxed) != send_errors {
                    format!("sending failed: {}", self.tx_rx.last_send_error())
                } else {
                    String::new()
                };
                return Err(ExchangeError::Deadline {
                    deadline_ms: deadline.as_secs_f64() * 1e3,
                    cause,
                });
            }
        };
        let round_trip = t0.elapsed();
        for (sd, inp) in self.group.iter(self.md).zip(self.inputs.iter_mut()) {
            let io = sd.inputs_raw();
            if io.len() == inp.len() {
                inp.copy_from_slice(&io);
            }
        }
        let not_op = r
            .subdevice_states
            .iter()
            .enumerate()
            .find(|(_, s)| **s != SubDeviceState::Op)
            .map(|(i, s)| (i, *s));
        Ok(Exchange {
            working_counter: r.working_counter,
            round_trip,
            all_op: not_op.is_none() && r.subdevice_states.len() == self.layout.slots.len(),
            not_op,
        })
    }

    /// Outputs to zero (0 V, enable off) and two exchanges, then the group back to INIT, all
    /// within `budget` (a SubDevice that does not follow is left to the next scan, which resets
    /// every SubDevice to INIT anyway).
    pub fn shutdown(self, deadline: Duration, budget: Duration) -> Result<(), BusError> {
        let end = Instant::now() + budget;
        let mut s = self;
        for o in &mut s.outputs {
            o.fill(0);
        }
        let _ = s.exchange(deadline);
        let _ = s.exchange(deadline);
        let e = |e: ethercrab::error::Error| BusError::Release(format!("{e:?}"));
        let (md, group) = (s.md, s.group);
        let leave = async move {
            let g = group.into_safe_op(md).await.map_err(e)?;
            let g = g.into_pre_op(md).await.map_err(e)?;
            g.into_init(md).await.map_err(e)?;
            Ok(())
        };
        run_until(&s.tx_rx, leave, end).unwrap_or_else(|| {
            Err(BusError::OutOfTime {
                what: "leaving OP".into(),
                budget_s: budget.as_secs_f64(),
            })
        })
    }
}
