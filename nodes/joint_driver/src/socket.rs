//! The driver's own EtherCAT TX/RX thread on a raw `AF_PACKET` socket (Linux, CAP_NET_RAW).
//!
//! ethercrab's `tx_rx_task` ends (and the bus with it) on the first reply it cannot place, e.g. a
//! reply that comes back after the cycle stopped waiting for it. The cycle abandons a frame after
//! its per-cycle deadline (a lost frame must be judged within 2 cycles), so a late reply is
//! possible on any real network; this loop counts such a reply as stray and carries on.

use ethercrab::{PduRx, PduTx};
use std::io;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::task::{Wake, Waker};
use std::time::Duration;

const ETHERTYPE_ECAT: u16 = 0x88A4;
/// `sll_pkttype` of a frame this host sent (seen again by its own packet socket).
const PACKET_OUTGOING: u8 = 4;

/// What the TX/RX thread saw, for `/diagnostics` and the lost-frame message.
#[derive(Debug, Default)]
pub struct TxRxStats {
    pub sent: AtomicU64,
    pub received: AtomicU64,
    /// replies that belong to no frame in flight (late after the cycle's deadline, duplicates)
    pub stray: AtomicU64,
    pub send_errors: AtomicU64,
    pub last_send_error: Mutex<String>,
}

impl TxRxStats {
    pub fn last_send_error(&self) -> String {
        self.last_send_error
            .lock()
            .map(|s| s.clone())
            .unwrap_or_default()
    }
}

struct RawSocket {
    fd: libc::c_int,
    event_fd: libc::c_int,
    ifindex: libc::c_int,
}

/// Wakes the TX/RX thread through its eventfd (a frame became sendable).
struct EventWaker(libc::c_int);

impl Wake for EventWaker {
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

impl RawSocket {
    fn open(interface: &str) -> io::Result<Self> {
        let name = std::ffi::CString::new(interface)
            .map_err(|_| io::Error::new(io::ErrorKind::InvalidInput, "interface name has a NUL"))?;
        // SAFETY: plain libc calls with valid arguments; the fds are owned by the returned value.
        unsafe {
            let ifindex = libc::if_nametoindex(name.as_ptr()) as libc::c_int;
            if ifindex == 0 {
                return Err(io::Error::new(
                    io::ErrorKind::NotFound,
                    format!("no network interface '{interface}'"),
                ));
            }
            let proto = ETHERTYPE_ECAT.to_be() as libc::c_int;
            let fd = libc::socket(
                libc::AF_PACKET,
                libc::SOCK_RAW | libc::SOCK_CLOEXEC | libc::SOCK_NONBLOCK,
                proto,
            );
            if fd < 0 {
                return Err(io::Error::last_os_error());
            }
            let mut addr: libc::sockaddr_ll = std::mem::zeroed();
            addr.sll_family = libc::AF_PACKET as u16;
            addr.sll_protocol = ETHERTYPE_ECAT.to_be();
            addr.sll_ifindex = ifindex;
            if libc::bind(
                fd,
                &addr as *const libc::sockaddr_ll as *const libc::sockaddr,
                std::mem::size_of::<libc::sockaddr_ll>() as u32,
            ) < 0
            {
                let e = io::Error::last_os_error();
                libc::close(fd);
                return Err(e);
            }
            let event_fd = libc::eventfd(0, libc::EFD_NONBLOCK | libc::EFD_CLOEXEC);
            if event_fd < 0 {
                let e = io::Error::last_os_error();
                libc::close(fd);
                return Err(e);
            }
            Ok(Self {
                fd,
                event_fd,
                ifindex,
            })
        }
    }

    fn send(&self, frame: &[u8]) -> io::Result<usize> {
        // SAFETY: the address and frame are valid for the lengths given.
        unsafe {
            let mut addr: libc::sockaddr_ll = std::mem::zeroed();
            addr.sll_family = libc::AF_PACKET as u16;
            addr.sll_protocol = ETHERTYPE_ECAT.to_be();
            addr.sll_ifindex = self.ifindex;
            addr.sll_halen = 6;
            addr.sll_addr[..6].copy_from_slice(&frame[0..6]);
            let n = libc::sendto(
                self.fd,
                frame.as_ptr() as *const libc::c_void,
                frame.len(),
                0,
                &addr as *const libc::sockaddr_ll as *const libc::sockaddr,
                std::mem::size_of::<libc::sockaddr_ll>() as u32,
            );
            if n < 0 {
                return Err(io::Error::last_os_error());
            }
            Ok(n as usize)
        }
    }

    /// Waits until a frame arrives, the waker fires, or `timeout`.
    fn wait(&self, timeout: Duration) {
        let mut fds = [
            libc::pollfd {
                fd: self.fd,
                events: libc::POLLIN,
                revents: 0,
            },
            libc::pollfd {
                fd: self.event_fd,
                events: libc::POLLIN,
                revents: 0,
            },
        ];
        let ms = timeout.as_millis().min(i32::MAX as u128) as i32;
        // SAFETY: two valid pollfds.
        unsafe {
            libc::poll(fds.as_mut_ptr(), 2, ms);
            let mut v: u64 = 0;
            libc::read(self.event_fd, &mut v as *mut u64 as *mut libc::c_void, 8);
        }
    }

    /// One received frame (not our own outgoing copy), if any is queued.
    fn try_recv(&self, buf: &mut [u8]) -> io::Result<Option<usize>> {
        loop {
            // SAFETY: buf and addr are valid for the lengths given.
            let (n, kind) = unsafe {
                let mut addr: libc::sockaddr_ll = std::mem::zeroed();
                let mut len = std::mem::size_of::<libc::sockaddr_ll>() as libc::socklen_t;
                let n = libc::recvfrom(
                    self.fd,
                    buf.as_mut_ptr() as *mut libc::c_void,
                    buf.len(),
                    libc::MSG_DONTWAIT,
                    &mut addr as *mut libc::sockaddr_ll as *mut libc::sockaddr,
                    &mut len,
                );
                (n, addr.sll_pkttype)
            };
            if n < 0 {
                let e = io::Error::last_os_error();
                return match e.kind() {
                    io::ErrorKind::WouldBlock => Ok(None),
                    io::ErrorKind::Interrupted => continue,
                    _ => Err(e),
                };
            }
            if kind == PACKET_OUTGOING {
                continue;
            }
            return Ok(Some(n as usize));
        }
    }
}

impl Drop for RawSocket {
    fn drop(&mut self) {
        // SAFETY: the fds are ours.
        unsafe {
            libc::close(self.fd);
            libc::close(self.event_fd);
        }
    }
}

/// Opens `interface` and starts the TX/RX thread (runs for the life of the process).
pub fn spawn_tx_rx(
    interface: &str,
    mut tx: PduTx<'static>,
    mut rx: PduRx<'static>,
) -> io::Result<Arc<TxRxStats>> {
    let sock = RawSocket::open(interface)?;
    let stats = Arc::new(TxRxStats::default());
    let st = stats.clone();
    std::thread::Builder::new()
        .name("ethercat-txrx".into())
        .spawn(move || {
            let waker = Waker::from(Arc::new(EventWaker(sock.event_fd)));
            let mut buf = vec![0u8; 2048];
            loop {
                // register first, then look: a frame marked sendable after the look still wakes us
                tx.replace_waker(&waker);
                if tx.should_exit() {
                    return;
                }
                let mut send_failed = false;
                while let Some(frame) = tx.next_sendable_frame() {
                    let r = frame.send_blocking(|data| {
                        sock.send(data).map_err(|e| {
                            if let Ok(mut s) = st.last_send_error.lock() {
                                *s = e.to_string();
                            }
                            ethercrab::error::Error::SendFrame
                        })
                    });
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
                sock.wait(if send_failed {
                    Duration::from_millis(1)
                } else {
                    Duration::from_millis(50)
                });
                loop {
                    match sock.try_recv(&mut buf) {
                        Ok(Some(n)) => match rx.receive_frame(&buf[..n]) {
                            Ok(ethercrab::ReceiveAction::Processed) => {
                                st.received.fetch_add(1, Ordering::Relaxed);
                            }
                            Ok(ethercrab::ReceiveAction::Ignored) => {}
                            Err(_) => {
                                st.stray.fetch_add(1, Ordering::Relaxed);
                            }
                        },
                        Ok(None) => break,
                        Err(_) => {
                            std::thread::sleep(Duration::from_millis(1));
                            break;
                        }
                    }
                }
            }
        })?;
    Ok(stats)
}
