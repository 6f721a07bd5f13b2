//! The EtherCAT side of the driver: open the interface, scan, compare every SubDevice's identity
//! with the bus layout, bring the group to OP, and exchange process data (ethercrab MainDevice).

use crate::socket::{spawn_tx_rx, TxRxStats};
use ethercrab::std::ethercat_now;
use ethercrab::subdevice_group::Op;
use ethercrab::{
    DefaultLock, MainDevice, MainDeviceConfig, PduStorage, RetryBehaviour, SubDeviceGroup,
    SubDeviceState, Timeouts,
};
use limbact_ethercat_layout::{BusLayout, Identity};
use std::sync::atomic::Ordering;
use std::sync::{Arc, OnceLock};
use std::time::{Duration, Instant};

pub const MAX_SUBDEVICES: usize = 16;
pub const MAX_PDI: usize = 256;
const MAX_FRAMES: usize = 16;
const MAX_PDU_DATA: usize = PduStorage::element_size(1100);

static PDU_STORAGE: PduStorage<MAX_FRAMES, MAX_PDU_DATA> = PduStorage::new();
type Shared = (String, &'static MainDevice<'static>, Arc<TxRxStats>);
static MAIN_DEVICE: OnceLock<Shared> = OnceLock::new();

pub type OpGroup = SubDeviceGroup<MAX_SUBDEVICES, MAX_PDI, DefaultLock, Op>;

/// What a configure refused, or what the bus did wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BusError {
    #[error("opening the interface: {0}")]
    Open(String),
    #[error("scanning the bus: {0}")]
    Scan(String),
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
    frame_timeout: Duration,
) -> Result<(&'static MainDevice<'static>, Arc<TxRxStats>), BusError> {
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
            pdu: frame_timeout,
            state_transition: Duration::from_secs(5),
            eeprom: Duration::from_millis(100),
            wait_loop_delay: Duration::from_millis(1),
            ..Timeouts::default()
        },
        MainDeviceConfig {
            dc_static_sync_iterations: 0,
            // no resend: a frame is sent once; the cyclic exchange judges a frame not back
            // within its deadline (joint_driver's frame_deadline_s) as lost, and
            // `frame_timeout` bounds how long a frame of the scan and configure is waited for
            retry_behaviour: RetryBehaviour::None,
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
    pub tx_rx: Arc<TxRxStats>,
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

/// Opens, scans, checks identities and image sizes, goes to OP with all outputs zero.
pub fn configure(
    interface: &str,
    layout: &BusLayout,
    frame_timeout: Duration,
) -> Result<Bus, BusError> {
    let (md, tx_rx) = main_device(interface, frame_timeout)?;
    futures_lite::future::block_on(async {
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
            if io.inputs().len() != slot.inputs.bytes() {
                return Err(BusError::ImageSize {
                    slot: slot.name.clone(),
                    what: "input",
                    expected: slot.inputs.bytes(),
                    found: io.inputs().len(),
                });
            }
            if io.outputs().len() != slot.outputs.bytes() {
                return Err(BusError::ImageSize {
                    slot: slot.name.clone(),
                    what: "output",
                    expected: slot.outputs.bytes(),
                    found: io.outputs().len(),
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
        // the reply is looked at before the timer: a reply that is in when this thread wakes
        // late (its own stall) counts as in time
        let r = futures_lite::future::block_on(futures_lite::future::or(
            async { Some(self.group.tx_rx(self.md).await) },
            async {
                async_io::Timer::after(deadline).await;
                None
            },
        ));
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

    /// Outputs to zero (0 V, enable off) and two exchanges, then the group back to INIT.
    pub fn shutdown(self, deadline: Duration) -> Result<(), BusError> {
        let mut s = self;
        for o in &mut s.outputs {
            o.fill(0);
        }
        let _ = s.exchange(deadline);
        let _ = s.exchange(deadline);
        let e = |e: ethercrab::error::Error| BusError::Release(format!("{e:?}"));
        futures_lite::future::block_on(async {
            let g = s.group.into_safe_op(s.md).await.map_err(e)?;
            let g = g.into_pre_op(s.md).await.map_err(e)?;
            g.into_init(s.md).await.map_err(e)?;
            Ok(())
        })
    }
}
