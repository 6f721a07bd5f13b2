//! A raw `AF_PACKET` socket bound to one interface for one EtherType (Linux, needs CAP_NET_RAW):
//! what the EtherCAT MainDevice (`joint_driver`) and the segment emulator (`limbact-sim ethercat`)
//! send and receive their frames on. The tests only ever open it on a veth end inside a network
//! namespace made for the purpose.
//!
//! The socket is non-blocking; [`RawSocket::wait`] waits (with nanosecond resolution, `ppoll`)
//! until a frame is queued, another descriptor is readable, or a timeout.

use std::io;
use std::os::fd::RawFd;
use std::time::Duration;

/// EtherType of EtherCAT frames.
pub const ETHERTYPE_ECAT: u16 = 0x88A4;

/// `sll_pkttype` of a frame this host sent (a packet socket sees its own frames again).
pub const PACKET_OUTGOING: u8 = 4;

/// One received frame: its length in the buffer and its `sll_pkttype`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Received {
    pub len: usize,
    pub packet_type: u8,
}

impl Received {
    /// The frame was sent by this host (its own copy, not an answer).
    pub fn is_outgoing(&self) -> bool {
        self.packet_type == PACKET_OUTGOING
    }
}

pub struct RawSocket {
    fd: libc::c_int,
    ifindex: libc::c_int,
    ethertype: u16,
}

impl RawSocket {
    /// Opens a non-blocking packet socket bound to `interface` for `ethertype`.
    pub fn open(interface: &str, ethertype: u16) -> io::Result<Self> {
        let name = std::ffi::CString::new(interface)
            .map_err(|_| io::Error::new(io::ErrorKind::InvalidInput, "interface name has a NUL"))?;
        // SAFETY: plain libc calls with valid arguments; the fd is owned by the returned value.
        unsafe {
            let ifindex = libc::if_nametoindex(name.as_ptr()) as libc::c_int;
            if ifindex == 0 {
                return Err(io::Error::new(
                    io::ErrorKind::NotFound,
                    format!("no network interface '{interface}'"),
                ));
            }
            let fd = libc::socket(
                libc::AF_PACKET,
                libc::SOCK_RAW | libc::SOCK_CLOEXEC | libc::SOCK_NONBLOCK,
                ethertype.to_be() as libc::c_int,
            );
            if fd < 0 {
                return Err(io::Error::last_os_error());
            }
            let socket = Self {
                fd,
                ifindex,
                ethertype,
            };
            let addr = socket.address(None);
            if libc::bind(
                fd,
                &addr as *const libc::sockaddr_ll as *const libc::sockaddr,
                std::mem::size_of::<libc::sockaddr_ll>() as u32,
            ) < 0
            {
                return Err(io::Error::last_os_error()); // the fd is closed by Drop
            }
            Ok(socket)
        }
    }

    fn address(&self, destination: Option<&[u8]>) -> libc::sockaddr_ll {
        // SAFETY: sockaddr_ll is plain data; all-zero is a valid value.
        let mut addr: libc::sockaddr_ll = unsafe { std::mem::zeroed() };
        addr.sll_family = libc::AF_PACKET as u16;
        addr.sll_protocol = self.ethertype.to_be();
        addr.sll_ifindex = self.ifindex;
        if let Some(mac) = destination {
            addr.sll_halen = 6;
            addr.sll_addr[..6].copy_from_slice(mac);
        }
        addr
    }

    /// The socket's descriptor (e.g. to wait on it together with others).
    pub fn fd(&self) -> RawFd {
        self.fd
    }

    /// Sends one Ethernet frame (destination MAC = its first 6 bytes); returns the bytes sent.
    pub fn send(&self, frame: &[u8]) -> io::Result<usize> {
        if frame.len() < 14 {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!("a frame of {} bytes has no Ethernet header", frame.len()),
            ));
        }
        let addr = self.address(Some(&frame[0..6]));
        // SAFETY: the address and frame are valid for the lengths given.
        let n = unsafe {
            libc::sendto(
                self.fd,
                frame.as_ptr() as *const libc::c_void,
                frame.len(),
                0,
                &addr as *const libc::sockaddr_ll as *const libc::sockaddr,
                std::mem::size_of::<libc::sockaddr_ll>() as u32,
            )
        };
        if n < 0 {
            return Err(io::Error::last_os_error());
        }
        Ok(n as usize)
    }

    /// One queued frame, if any (does not wait).
    pub fn try_recv(&self, buf: &mut [u8]) -> io::Result<Option<Received>> {
        loop {
            // SAFETY: buf and addr are valid for the lengths given.
            let (n, packet_type) = unsafe {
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
            return Ok(Some(Received {
                len: n as usize,
                packet_type,
            }));
        }
    }

    /// Waits until a frame is queued, `also` (another descriptor, e.g. an eventfd) is readable, or
    /// `timeout` has passed. Returns whether the socket is readable.
    pub fn wait(&self, also: Option<RawFd>, timeout: Duration) -> io::Result<bool> {
        let mut fds = [
            libc::pollfd {
                fd: self.fd,
                events: libc::POLLIN,
                revents: 0,
            },
            libc::pollfd {
                fd: also.unwrap_or(-1),
                events: libc::POLLIN,
                revents: 0,
            },
        ];
        let ts = libc::timespec {
            tv_sec: timeout.as_secs().min(i32::MAX as u64) as libc::time_t,
            tv_nsec: timeout.subsec_nanos() as libc::c_long,
        };
        let n = if also.is_some() { 2 } else { 1 };
        // SAFETY: `n` valid pollfds and a valid timespec; no signal mask change.
        let r = unsafe { libc::ppoll(fds.as_mut_ptr(), n, &ts, std::ptr::null()) };
        if r < 0 {
            let e = io::Error::last_os_error();
            if e.kind() == io::ErrorKind::Interrupted {
                return Ok(false);
            }
            return Err(e);
        }
        Ok(fds[0].revents & libc::POLLIN != 0)
    }

    /// Waits up to `timeout` for one frame.
    pub fn recv(&self, buf: &mut [u8], timeout: Duration) -> io::Result<Option<Received>> {
        if let Some(r) = self.try_recv(buf)? {
            return Ok(Some(r));
        }
        if !self.wait(None, timeout)? {
            return Ok(None);
        }
        self.try_recv(buf)
    }
}

impl Drop for RawSocket {
    fn drop(&mut self) {
        // SAFETY: the fd is ours.
        unsafe {
            libc::close(self.fd);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_unknown_interface_is_refused_naming_it() {
        let e = RawSocket::open("no-such-if0", ETHERTYPE_ECAT)
            .err()
            .expect("refused");
        assert!(e.to_string().contains("no-such-if0"), "{e}");
    }

    #[test]
    fn an_interface_name_with_a_nul_is_refused() {
        let e = RawSocket::open("ec\0m", ETHERTYPE_ECAT)
            .err()
            .expect("refused");
        assert_eq!(e.kind(), io::ErrorKind::InvalidInput);
    }
}
