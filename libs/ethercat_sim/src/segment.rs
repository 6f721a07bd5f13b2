//! The segment: the SubDevices in bus order, and what happens to one EtherCAT frame on its way
//! through them (datagram commands, auto-increment and configured addressing, logical addressing
//! through the FMMUs, working counters), plus fault injection.

use crate::esc::{AlState, Esc};
use limbact_ethercat_layout::BusLayout;
use std::time::Duration;

pub const ETHERTYPE_ECAT: u16 = 0x88A4;
const ETH_HEADER: usize = 14;
const DATAGRAM_HEADER: usize = 10;

/// Datagram command codes (ETG.1000.4).
pub mod cmd {
    pub const NOP: u8 = 0;
    pub const APRD: u8 = 1;
    pub const APWR: u8 = 2;
    pub const APRW: u8 = 3;
    pub const FPRD: u8 = 4;
    pub const FPWR: u8 = 5;
    pub const FPRW: u8 = 6;
    pub const BRD: u8 = 7;
    pub const BWR: u8 = 8;
    pub const BRW: u8 = 9;
    pub const LRD: u8 = 10;
    pub const LWR: u8 = 11;
    pub const LRW: u8 = 12;
    pub const ARMW: u8 = 13;
    pub const FRMW: u8 = 14;
}

/// Faults the emulator can be told to inject.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Faults {
    /// drop this many of the next frames (no answer)
    pub drop_next: u64,
    /// drop every Nth frame (0 = never)
    pub drop_every: u64,
    /// answer nothing at all
    pub silent: bool,
    /// add one to the working counter of the next N logical (LRD/LWR/LRW) datagrams
    pub corrupt_wkc_next: u64,
}

/// Counters of what the segment did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SegmentStats {
    pub frames: u64,
    pub answered: u64,
    pub dropped: u64,
    pub malformed: u64,
    pub logical_datagrams: u64,
}

pub struct Segment {
    pub escs: Vec<Esc>,
    pub faults: Faults,
    pub stats: SegmentStats,
}

/// Why a frame was not answered.
#[derive(Debug, Clone, PartialEq)]
pub enum Ignored {
    NotEtherCat,
    /// a frame a SubDevice already processed (its source MAC has the locally administered bit)
    AlreadyProcessed,
    Malformed(Malformed),
    Dropped,
}

/// What is wrong with an EtherCAT frame the segment cannot process (byte offsets in the EtherCAT
/// payload, after the Ethernet header).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Malformed {
    #[error("EtherCAT header type {0} is not 1 (PDU)")]
    NotPdu(u16),
    #[error("header length {length} beyond the frame ({room})")]
    LengthBeyondFrame { length: usize, room: usize },
    #[error("datagram header at byte {at} runs past the frame")]
    HeaderPastFrame { at: usize },
    #[error("datagram at byte {at} ({data_bytes} data bytes) runs past the frame")]
    DatagramPastFrame { at: usize, data_bytes: usize },
}

impl Segment {
    pub fn new(bus: &BusLayout) -> Self {
        let n = bus.slots.len();
        Self {
            escs: bus
                .slots
                .iter()
                .enumerate()
                .map(|(i, s)| Esc::new(s.clone(), i, i + 1 == n))
                .collect(),
            faults: Faults::default(),
            stats: SegmentStats::default(),
        }
    }

    pub fn tick(&mut self, now: Duration) {
        for e in &mut self.escs {
            e.tick(now);
        }
    }

    /// Processes one Ethernet frame and returns the frame that comes back to the MainDevice, or
    /// why there is none. Every EtherCAT frame is answered at most once.
    pub fn handle_frame(&mut self, frame: &[u8], now: Duration) -> Result<Vec<u8>, Ignored> {
        if frame.len() < ETH_HEADER + 2
            || u16::from_be_bytes([frame[12], frame[13]]) != ETHERTYPE_ECAT
        {
            return Err(Ignored::NotEtherCat);
        }
        if frame[6] & 0x02 != 0 {
            return Err(Ignored::AlreadyProcessed);
        }
        self.stats.frames += 1;
        let mut out = frame.to_vec();
        if let Err(e) = self.process(&mut out[ETH_HEADER..], now) {
            self.stats.malformed += 1;
            return Err(Ignored::Malformed(e));
        }
        if self.faults.silent {
            self.stats.dropped += 1;
            return Err(Ignored::Dropped);
        }
        if self.faults.drop_next > 0 {
            self.faults.drop_next -= 1;
            self.stats.dropped += 1;
            return Err(Ignored::Dropped);
        }
        if self.faults.drop_every > 0 && self.stats.frames.is_multiple_of(self.faults.drop_every) {
            self.stats.dropped += 1;
            return Err(Ignored::Dropped);
        }
        out[6] |= 0x02; // the first SubDevice marks the frame as processed
        self.stats.answered += 1;
        Ok(out)
    }

    fn process(&mut self, payload: &mut [u8], now: Duration) -> Result<(), Malformed> {
        let header = u16::from_le_bytes([payload[0], payload[1]]);
        let length = (header & 0x07FF) as usize;
        if header >> 12 != 1 {
            return Err(Malformed::NotPdu(header >> 12));
        }
        if length + 2 > payload.len() {
            return Err(Malformed::LengthBeyondFrame {
                length,
                room: payload.len() - 2,
            });
        }
        let mut at = 2;
        let end = 2 + length;
        loop {
            if at + DATAGRAM_HEADER + 2 > end {
                return Err(Malformed::HeaderPastFrame { at });
            }
            let len_field = u16::from_le_bytes([payload[at + 6], payload[at + 7]]);
            let dlen = (len_field & 0x07FF) as usize;
            let more = len_field & 0x8000 != 0;
            let data_at = at + DATAGRAM_HEADER;
            if data_at + dlen + 2 > end {
                return Err(Malformed::DatagramPastFrame {
                    at,
                    data_bytes: dlen,
                });
            }
            let command = payload[at];
            let mut address = [0u8; 4];
            address.copy_from_slice(&payload[at + 2..at + 6]);
            let (data_and_wkc, _) = payload[data_at..].split_at_mut(dlen + 2);
            let (data, wkc_bytes) = data_and_wkc.split_at_mut(dlen);
            let mut wkc = u16::from_le_bytes([wkc_bytes[0], wkc_bytes[1]]);
            let new_address = self.datagram(command, address, data, &mut wkc, now);
            payload[at + 2..at + 6].copy_from_slice(&new_address);
            payload[data_at + dlen..data_at + dlen + 2].copy_from_slice(&wkc.to_le_bytes());
            at = data_at + dlen + 2;
            if !more {
                return Ok(());
            }
        }
    }

    /// One datagram through every SubDevice in bus order; returns the address field as it leaves
    /// the last one (auto-increment addresses are incremented by each SubDevice).
    fn datagram(
        &mut self,
        command: u8,
        address: [u8; 4],
        data: &mut [u8],
        wkc: &mut u16,
        now: Duration,
    ) -> [u8; 4] {
        let mut adp = u16::from_le_bytes([address[0], address[1]]);
        let ado = u16::from_le_bytes([address[2], address[3]]);
        let logical = u32::from_le_bytes(address);
        let mut logical_hit = false;
        for esc in &mut self.escs {
            match command {
                cmd::APRD | cmd::APWR | cmd::APRW | cmd::ARMW => {
                    let me = adp == 0;
                    match command {
                        cmd::APRD if me => {
                            esc.read(ado, data, now);
                            *wkc += 1;
                        }
                        cmd::APWR if me => {
                            esc.write(ado, data, now);
                            *wkc += 1;
                        }
                        cmd::APRW if me => {
                            read_write(esc, ado, data, now);
                            *wkc += 3;
                        }
                        cmd::ARMW if me => {
                            esc.read(ado, data, now);
                            *wkc += 1;
                        }
                        cmd::ARMW => {
                            esc.write(ado, data, now);
                            *wkc += 1;
                        }
                        _ => {}
                    }
                    adp = adp.wrapping_add(1);
                }
                cmd::FPRD | cmd::FPWR | cmd::FPRW | cmd::FRMW => {
                    let me = esc.station_address() == adp;
                    match command {
                        cmd::FPRD if me => {
                            esc.read(ado, data, now);
                            *wkc += 1;
                        }
                        cmd::FPWR if me => {
                            esc.write(ado, data, now);
                            *wkc += 1;
                        }
                        cmd::FPRW if me => {
                            read_write(esc, ado, data, now);
                            *wkc += 3;
                        }
                        cmd::FRMW if me => {
                            esc.read(ado, data, now);
                            *wkc += 1;
                        }
                        cmd::FRMW => {
                            esc.write(ado, data, now);
                            *wkc += 1;
                        }
                        _ => {}
                    }
                }
                cmd::BRD => {
                    let mut mine = vec![0u8; data.len()];
                    esc.read(ado, &mut mine, now);
                    for (d, m) in data.iter_mut().zip(mine) {
                        *d |= m;
                    }
                    *wkc += 1;
                    adp = adp.wrapping_add(1);
                }
                cmd::BWR => {
                    esc.write(ado, data, now);
                    *wkc += 1;
                    adp = adp.wrapping_add(1);
                }
                cmd::BRW => {
                    let mut mine = vec![0u8; data.len()];
                    esc.read(ado, &mut mine, now);
                    esc.write(ado, data, now);
                    for (d, m) in data.iter_mut().zip(mine) {
                        *d |= m;
                    }
                    *wkc += 3;
                    adp = adp.wrapping_add(1);
                }
                cmd::LRD | cmd::LWR | cmd::LRW => {
                    let (read, written) = logical_access(esc, command, logical, data, now);
                    logical_hit = true;
                    match command {
                        cmd::LRD => *wkc += u16::from(read),
                        cmd::LWR => *wkc += u16::from(written),
                        _ => *wkc += u16::from(read) + 2 * u16::from(written),
                    }
                }
                _ => {}
            }
        }
        if logical_hit {
            self.stats.logical_datagrams += 1;
            if self.faults.corrupt_wkc_next > 0 {
                self.faults.corrupt_wkc_next -= 1;
                *wkc = wkc.wrapping_add(1);
            }
        }
        if matches!(command, cmd::LRD | cmd::LWR | cmd::LRW | cmd::NOP) {
            address
        } else {
            let mut a = address;
            a[0..2].copy_from_slice(&adp.to_le_bytes());
            a
        }
    }

    /// Slot indices of the SubDevices in OP.
    pub fn in_op(&self) -> Vec<bool> {
        self.escs.iter().map(|e| e.state() == AlState::Op).collect()
    }
}

fn read_write(esc: &mut Esc, ado: u16, data: &mut [u8], now: Duration) {
    let mut old = vec![0u8; data.len()];
    esc.read(ado, &mut old, now);
    esc.write(ado, data, now);
    data.copy_from_slice(&old);
}

/// One FMMU register set (0x0600 + 16·n).
#[derive(Debug, Clone, Copy)]
struct Fmmu {
    logical_start: u32,
    length: u16,
    start_bit: u8,
    stop_bit: u8,
    physical_start: u16,
    physical_bit: u8,
    read: bool,
    write: bool,
    active: bool,
}

fn fmmu(esc: &Esc, n: usize) -> Fmmu {
    let a = crate::esc::REG_FMMU0 as usize + 16 * n;
    let m = &esc.mem[a..a + 16];
    Fmmu {
        logical_start: u32::from_le_bytes([m[0], m[1], m[2], m[3]]),
        length: u16::from_le_bytes([m[4], m[5]]),
        start_bit: m[6] & 7,
        stop_bit: m[7] & 7,
        physical_start: u16::from_le_bytes([m[8], m[9]]),
        physical_bit: m[10] & 7,
        read: m[11] & 1 != 0,
        write: m[11] & 2 != 0,
        active: m[12] & 1 != 0,
    }
}

/// Copies between the datagram's logical window and the ESC's memory through every active FMMU
/// (bit-exact: start and stop bits are honoured). Returns (some FMMU read, some FMMU wrote).
fn logical_access(
    esc: &mut Esc,
    command: u8,
    logical: u32,
    data: &mut [u8],
    now: Duration,
) -> (bool, bool) {
    let mut read = false;
    let mut written = false;
    let window_start = logical as u64 * 8;
    let window_end = window_start + data.len() as u64 * 8;
    for n in 0..8 {
        let f = fmmu(esc, n);
        if !f.active || f.length == 0 {
            continue;
        }
        let first = f.logical_start as u64 * 8 + f.start_bit as u64;
        let last = (f.logical_start as u64 + f.length as u64 - 1) * 8 + f.stop_bit as u64;
        let lo = first.max(window_start);
        let hi = (last + 1).min(window_end);
        if lo >= hi {
            continue;
        }
        let phys_first = f.physical_start as u64 * 8 + f.physical_bit as u64;
        if f.read && command != cmd::LWR {
            // outputs of the ESC go into the frame (inputs to the MainDevice)
            let pb = (phys_first + (lo - first)) / 8;
            let pe = (phys_first + (hi - first)).div_ceil(8);
            let mut mem = vec![0u8; (pe - pb) as usize];
            esc.read(pb as u16, &mut mem, now);
            for bit in lo..hi {
                let p = phys_first + (bit - first) - pb * 8;
                let v = mem[(p / 8) as usize] >> (p % 8) & 1;
                let d = (bit - window_start) as usize;
                if v == 1 {
                    data[d / 8] |= 1 << (d % 8);
                } else {
                    data[d / 8] &= !(1 << (d % 8));
                }
            }
            read = true;
        }
        if f.write && command != cmd::LRD {
            let pb = (phys_first + (lo - first)) / 8;
            let pe = (phys_first + (hi - first)).div_ceil(8);
            let mut mem = vec![0u8; (pe - pb) as usize];
            esc.read(pb as u16, &mut mem, now);
            for bit in lo..hi {
                let p = phys_first + (bit - first) - pb * 8;
                let d = (bit - window_start) as usize;
                let v = data[d / 8] >> (d % 8) & 1;
                if v == 1 {
                    mem[(p / 8) as usize] |= 1 << (p % 8);
                } else {
                    mem[(p / 8) as usize] &= !(1 << (p % 8));
                }
            }
            esc.write(pb as u16, &mem, now);
            written = true;
        }
    }
    (read, written)
}
