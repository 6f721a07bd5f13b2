//! The driver's own EtherCAT TX/RX thread on a raw `AF_PACKET` socket (Linux, CAP_NET_RAW).
//!
//! ethercrab's `tx_rx_task` ends (and the bus with it) on the first reply it cannot place, e.g. a
//! reply that comes back after the cycle stopped waiting for it. The cycle abandons a frame after
//! its per-cycle deadline (a lost frame must be judged within 2 cycles), so a late reply is
//! possible on any real network; this loop counts such a reply as stray and carries on.
//!
//! ethercrab 0.7.1 releases an abandoned or timed-out frame by setting its slot's state to free
//! unconditionally, while this thread may hold the same slot between claiming it and marking it
//! sent (or received). A release inside that window is overwritten: the slot is then lost for
//! good, or a frame being written by its next owner is marked sendable half-written. So every
//! claim-to-mark step here, and every poll and abandonment of a frame's future by the driver
//! ([`crate::bus`]), holds [`TxRx::frames`]: the two never interleave.

use ethercrab::{PduRx, PduTx};
use limbact_raw_socket::{RawSocket, ETHERTYPE_ECAT};
use std::io;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::task::{Wake, Waker};
use std::time::Duration;

/// What the TX/RX thread shares with the driver: its counts (for `/diagnostics` and the
/// lost-frame message) and the lock of ethercrab's frame slots.
#[derive(Debug, Default)]
pub struct TxRx {
    pub sent: AtomicU64,
    pub received: AtomicU64,
    /// replies that belong to no frame in flight (late after the cycle's deadline, duplicates of
    /// a frame sent again by the scan's retries)
    pub stray: AtomicU64,
    pub send_errors: AtomicU64,
    pub last_send_error: Mutex<String>,
    /// held while a frame slot changes hands (see the module documentation)
    frames: Mutex<()>,
}

impl TxRx {
    pub fn last_send_error(&self) -> String {
        self.last_send_error
            .lock()
            .map(|s| s.clone())
            .unwrap_or_default()
    }

    /// The frame-slot lock (a poisoned lock is still a lock: it guards no data).
    pub fn frames(&self) -> MutexGuard<'_, ()> {
        self.frames.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// An eventfd that wakes the TX/RX thread (a frame became sendable).
struct EventFd(libc::c_int);

impl EventFd {
    fn new() -> io::Result<Self> {
        // SAFETY: plain libc call; the fd is owned by the returned value.
        let fd = unsafe { libc::eventfd(0, libc::EFD_NONBLOCK | libc::EFD_CLOEXEC) };
        if fd < 0 {
            return Err(io::Error::last_os_error());
        }
        Ok(Self(fd))
    }

    fn clear(&self) {
        let mut v: u64 = 0;
        // SAFETY: reads 8 bytes into a valid u64 from our eventfd.
        unsafe {
            libc::read(self.0, &mut v as *mut u64 as *mut libc::c_void, 8);
        }
    }
}

impl Drop for EventFd {
    fn drop(&mut self) {
        // SAFETY: the fd is ours.
        unsafe {
            libc::close(self.0);
        }
    }
}

impl Wake for EventFd {
    fn wake(self: Arc<Self>) {
        self.wake_by_ref();
    }
    fn wake_by_ref(self: &Arc<Self>) {
        let one: u64 = 1;
        // SAFETY: writes 8 bytes from a valid u64 to our eventfd.
        unsafe {
            libc::write(self.0, &one as *const u64 as *const libc::c_void, 8);
        }
    }
}

/// Opens `interface` and starts the TX/RX thread (runs for the life of the process).
pub fn spawn_tx_rx(
    interface: &str,
    mut tx: PduTx<'static>,
    mut rx: PduRx<'static>,
) -> io::Result<Arc<TxRx>> {
    let sock = RawSocket::open(interface, ETHERTYPE_ECAT)?;
    let event = Arc::new(EventFd::new()?);
    let shared = Arc::new(TxRx::default());
    let st = shared.clone();
    std::thread::Builder::new()
        .name("ethercat-txrx".into())
        .spawn(move || {
            let waker = Waker::from(event.clone());
            let mut buf = vec![0u8; 2048];
            loop {
                // register first, then look: a frame marked sendable after the look still wakes us
                tx.replace_waker(&waker);
                if tx.should_exit() {
                    return;
                }
                let mut send_failed = false;
                loop {
                    let frames = st.frames();
                    let Some(frame) = tx.next_sendable_frame() else {
                        break;
                    };
                    let r = frame.send_blocking(|data| {
                        sock.send(data).map_err(|e| {
                            if let Ok(mut s) = st.last_send_error.lock() {
                                *s = e.to_string();
                            }
                            ethercrab::error::Error::SendFrame
                        })
                    });
                    drop(frames);
                    match r {
                        Ok(_) => {
                            st.sent.fetch_add(1, Ordering::Relaxed);
                        }
                        Err(_) => {
                            // e.g. the link is down: the frame stays sendable until the cycle
                            // gives up on it; try again after a short wait, not in a busy loop
                            st.send_errors.fetch_add(1, Ordering::Relaxed);
                            send_failed = true;
                            break;
                        }
                    }
                }
                let wait = if send_failed {
                    Duration::from_millis(1)
                } else {
                    Duration::from_millis(50)
                };
                if sock.wait(Some(event.0), wait).is_err() {
                    std::thread::sleep(Duration::from_millis(1));
                }
                event.clear();
                loop {
                    match sock.try_recv(&mut buf) {
                        Ok(Some(r)) if r.is_outgoing() => {}
                        Ok(Some(r)) => {
                            let frames = st.frames();
                            let action = rx.receive_frame(&buf[..r.len]);
                            drop(frames);
                            match action {
                                Ok(ethercrab::ReceiveAction::Processed) => {
                                    st.received.fetch_add(1, Ordering::Relaxed);
                                }
                                Ok(ethercrab::ReceiveAction::Ignored) => {}
                                Err(_) => {
                                    st.stray.fetch_add(1, Ordering::Relaxed);
                                }
                            }
                        }
                        Ok(None) => break,
                        Err(_) => {
                            std::thread::sleep(Duration::from_millis(1));
                            break;
                        }
                    }
                }
            }
        })?;
    Ok(shared)
}
