//! One emulated EtherCAT SubDevice controller (ESC): 8 KiB of registers and process RAM, the SII
//! interface, the AL state machine with status codes, FMMUs, sync managers and the process-data
//! watchdog (register addresses from ESC-II, shared/design/ethercat-rig-facts.md §4).

use crate::sii;
use limbact_ethercat_layout::Slot;
use std::time::Duration;

pub const MEMORY_BYTES: usize = 0x2000;

pub const REG_TYPE: u16 = 0x0000;
pub const REG_STATION_ADDRESS: u16 = 0x0010;
pub const REG_DL_STATUS: u16 = 0x0110;
pub const REG_AL_CONTROL: u16 = 0x0120;
pub const REG_AL_STATUS: u16 = 0x0130;
pub const REG_AL_STATUS_CODE: u16 = 0x0134;
pub const REG_WD_DIVIDER: u16 = 0x0400;
pub const REG_WD_PDI: u16 = 0x0410;
pub const REG_WD_PD: u16 = 0x0420;
pub const REG_WD_STATUS: u16 = 0x0440;
pub const REG_WD_COUNTER: u16 = 0x0442;
pub const REG_SII_CONTROL: u16 = 0x0502;
pub const REG_SII_ADDRESS: u16 = 0x0504;
pub const REG_SII_DATA: u16 = 0x0508;
pub const REG_FMMU0: u16 = 0x0600;
pub const REG_SM0: u16 = 0x0800;
pub const REG_DC_SYSTEM_TIME: u16 = 0x0910;

/// AL states (register 0x0120/0x0130 bits 0–3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum AlState {
    Init = 1,
    PreOp = 2,
    SafeOp = 4,
    Op = 8,
}

impl AlState {
    pub fn name(self) -> &'static str {
        match self {
            Self::Init => "INIT",
            Self::PreOp => "PRE-OP",
            Self::SafeOp => "SAFE-OP",
            Self::Op => "OP",
        }
    }
}

/// AL status codes used here (ESC-II p.34).
pub mod al_code {
    pub const UNSPECIFIED: u16 = 0x0001;
    pub const INVALID_STATE_CHANGE: u16 = 0x0011;
    pub const UNKNOWN_STATE: u16 = 0x0012;
    pub const BOOTSTRAP_NOT_SUPPORTED: u16 = 0x0013;
    pub const SM_WATCHDOG: u16 = 0x001B;
    pub const INVALID_OUTPUT_CONFIG: u16 = 0x001D;
    pub const INVALID_INPUT_CONFIG: u16 = 0x001E;
}

/// What changed in an ESC that the emulator reports (stdout log, tests).
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    State {
        from: AlState,
        to: AlState,
    },
    Refused {
        state: AlState,
        requested: u8,
        code: u16,
    },
    WatchdogExpired {
        since_last_write: Duration,
    },
}

#[derive(Debug, Clone)]
pub struct Esc {
    pub slot: Slot,
    pub mem: Vec<u8>,
    pub sii: Vec<u8>,
    state: AlState,
    error: bool,
    /// time of the last MainDevice write into a watchdog-triggering sync manager
    last_output_write: Option<Duration>,
    watchdog_expired: bool,
    pub events: Vec<Event>,
}

fn get16(m: &[u8], a: u16) -> u16 {
    u16::from_le_bytes([m[a as usize], m[a as usize + 1]])
}
fn put16(m: &mut [u8], a: u16, v: u16) {
    m[a as usize..a as usize + 2].copy_from_slice(&v.to_le_bytes());
}

/// The registers of one sync manager as the MainDevice wrote them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmRegs {
    pub start: u16,
    pub length: u16,
    pub control: u8,
    pub enabled: bool,
}

impl Esc {
    /// `position` and `last` set the DL status (port 0 upstream open; port 1 open unless last).
    pub fn new(slot: Slot, position: usize, last: bool) -> Self {
        let sii = sii::image(&slot, 0x1000 + position as u32);
        let mut mem = vec![0u8; MEMORY_BYTES];
        mem[REG_TYPE as usize] = 0x11; // ET1100
        mem[0x0004] = 8; // FMMUs
        mem[0x0005] = 8; // sync managers
        mem[0x0006] = 8; // KiB process RAM
        mem[0x0007] = 0x0A; // ports 0, 1: EBUS; 2, 3: not implemented
        put16(&mut mem, 0x0008, 0x0000); // no DC, no extra features
                                         // DL status: PDI operational + watchdog ok, port 0 link + communication; port 1 likewise
                                         // when a device follows, else loop closed; ports 2, 3 closed
        let mut dl: u16 = 0x0001 | 0x0002 | 0x0010 | 0x0200 | 0x1000 | 0x4000;
        if last {
            dl |= 0x0400;
        } else {
            dl |= 0x0020 | 0x0800;
        }
        put16(&mut mem, REG_DL_STATUS, dl);
        put16(&mut mem, REG_AL_CONTROL, AlState::Init as u16);
        put16(&mut mem, REG_AL_STATUS, AlState::Init as u16);
        put16(&mut mem, REG_WD_DIVIDER, 2498);
        put16(&mut mem, REG_WD_PDI, 1000);
        put16(&mut mem, REG_WD_PD, 1000);
        put16(&mut mem, REG_WD_STATUS, 1);
        Self {
            slot,
            mem,
            sii,
            state: AlState::Init,
            error: false,
            last_output_write: None,
            watchdog_expired: false,
            events: Vec::new(),
        }
    }

    pub fn state(&self) -> AlState {
        self.state
    }
    pub fn error(&self) -> bool {
        self.error
    }
    pub fn status_code(&self) -> u16 {
        get16(&self.mem, REG_AL_STATUS_CODE)
    }
    pub fn station_address(&self) -> u16 {
        get16(&self.mem, REG_STATION_ADDRESS)
    }

    pub fn sm(&self, n: u8) -> SmRegs {
        let a = (REG_SM0 + 8 * n as u16) as usize;
        SmRegs {
            start: u16::from_le_bytes([self.mem[a], self.mem[a + 1]]),
            length: u16::from_le_bytes([self.mem[a + 2], self.mem[a + 3]]),
            control: self.mem[a + 4],
            enabled: self.mem[a + 6] & 1 == 1,
        }
    }

    /// Reads `buf.len()` bytes at `addr` (what a read datagram returns).
    pub fn read(&mut self, addr: u16, buf: &mut [u8], now: Duration) {
        if (addr as usize) <= REG_DC_SYSTEM_TIME as usize + 7
            && addr as usize + buf.len() > REG_DC_SYSTEM_TIME as usize
        {
            let t = now.as_nanos() as u64;
            self.mem[REG_DC_SYSTEM_TIME as usize..REG_DC_SYSTEM_TIME as usize + 8]
                .copy_from_slice(&t.to_le_bytes());
        }
        for (i, b) in buf.iter_mut().enumerate() {
            *b = self.mem.get(addr as usize + i).copied().unwrap_or(0);
        }
    }

    /// Writes `data` at `addr` and applies what the write means (AL control, SII command, watchdog).
    pub fn write(&mut self, addr: u16, data: &[u8], now: Duration) {
        let start = addr as usize;
        let end = (start + data.len()).min(MEMORY_BYTES);
        let covers = |reg: u16, len: usize| start < reg as usize + len && end > reg as usize;
        // read-only areas keep their value: identity/features, DL status, AL status and code,
        // watchdog status/counter
        let keep: Vec<(u16, usize)> = [
            (0x0000u16, 0x10usize),
            (REG_DL_STATUS, 2),
            (REG_AL_STATUS, 2),
            (REG_AL_STATUS_CODE, 2),
            (REG_WD_STATUS, 4),
        ]
        .into_iter()
        .filter(|&(r, l)| covers(r, l))
        .collect();
        let saved: Vec<Vec<u8>> = keep
            .iter()
            .map(|&(r, l)| self.mem[r as usize..r as usize + l].to_vec())
            .collect();
        let sm_before: Vec<SmRegs> = (0..8).map(|n| self.sm(n)).collect();
        self.mem[start..end].copy_from_slice(&data[..end - start]);
        for ((r, l), v) in keep.iter().zip(saved) {
            self.mem[*r as usize..*r as usize + l].copy_from_slice(&v);
        }
        // a sync manager's start and length are writable only while it is disabled
        for (n, before) in sm_before.iter().enumerate() {
            let a = REG_SM0 as usize + 8 * n;
            if before.enabled && covers(a as u16, 4) {
                self.mem[a..a + 2].copy_from_slice(&before.start.to_le_bytes());
                self.mem[a + 2..a + 4].copy_from_slice(&before.length.to_le_bytes());
            }
        }
        if covers(REG_AL_CONTROL, 1) {
            let v = get16(&self.mem, REG_AL_CONTROL);
            self.al_control(v);
        }
        if covers(REG_SII_CONTROL, 2) {
            self.sii_command();
        }
        // process data written into a watchdog-triggering output sync manager
        for n in 0..8 {
            let sm = self.sm(n);
            if sm.enabled
                && sm.length > 0
                && sm.control & 0x0C == 0x04
                && sm.control & 0x40 != 0
                && start < sm.start as usize + sm.length as usize
                && end > sm.start as usize
            {
                self.last_output_write = Some(now);
            }
        }
    }

    fn sii_command(&mut self) {
        let ctrl = get16(&self.mem, REG_SII_CONTROL);
        if ctrl & 0x0100 != 0 {
            let word = u32::from_le_bytes([
                self.mem[REG_SII_ADDRESS as usize],
                self.mem[REG_SII_ADDRESS as usize + 1],
                self.mem[REG_SII_ADDRESS as usize + 2],
                self.mem[REG_SII_ADDRESS as usize + 3],
            ]) as usize;
            for i in 0..4 {
                let b = self.sii.get(word * 2 + i).copied().unwrap_or(0xFF);
                self.mem[REG_SII_DATA as usize + i] = b;
            }
            put16(&mut self.mem, REG_SII_CONTROL, 0x0000);
        } else if ctrl & 0x0600 != 0 {
            // write and reload are not supported: command error
            put16(&mut self.mem, REG_SII_CONTROL, 0x2000);
        } else {
            // owner/enable bits only: no command, status idle
            put16(&mut self.mem, REG_SII_CONTROL, ctrl & 0x0001);
        }
    }

    fn set_status(&mut self, code: Option<u16>) {
        self.error = code.is_some();
        let v = self.state as u16 | if self.error { 0x10 } else { 0 };
        put16(&mut self.mem, REG_AL_STATUS, v);
        put16(&mut self.mem, REG_AL_STATUS_CODE, code.unwrap_or(0));
    }

    fn go(&mut self, to: AlState) {
        if to != self.state {
            self.events.push(Event::State {
                from: self.state,
                to,
            });
        }
        if to == AlState::Op && self.state != AlState::Op {
            self.watchdog_expired = false;
            self.last_output_write = None;
        }
        self.state = to;
    }

    fn refuse(&mut self, requested: u8, code: u16) {
        self.events.push(Event::Refused {
            state: self.state,
            requested,
            code,
        });
        self.set_status(Some(code));
    }

    fn pd_config_error(&self) -> Option<u16> {
        for (dir, code) in [
            (&self.slot.outputs, al_code::INVALID_OUTPUT_CONFIG),
            (&self.slot.inputs, al_code::INVALID_INPUT_CONFIG),
        ] {
            if dir.bits == 0 {
                continue;
            }
            let sm = self.sm(dir.sm_index);
            if !sm.enabled || sm.length as usize != dir.bytes() {
                return Some(code);
            }
        }
        None
    }

    /// A write of AL control: the requested state (bits 0–3) and the error acknowledge (bit 4).
    /// An error stays indicated (status bit 4 and code) until acknowledged; while it is, only the
    /// same or a lower state can be requested.
    fn al_control(&mut self, value: u16) {
        let requested = (value & 0x0F) as u8;
        if value & 0x10 != 0 {
            self.set_status(None);
        }
        let target = match requested {
            1 => AlState::Init,
            2 => AlState::PreOp,
            4 => AlState::SafeOp,
            8 => AlState::Op,
            3 => return self.refuse(requested, al_code::BOOTSTRAP_NOT_SUPPORTED),
            _ => return self.refuse(requested, al_code::UNKNOWN_STATE),
        };
        if self.error && target > self.state {
            return;
        }
        let allowed = match (self.state, target) {
            (a, b) if b <= a => true,
            (AlState::Init, AlState::PreOp) | (AlState::SafeOp, AlState::Op) => true,
            (AlState::PreOp, AlState::SafeOp) => {
                if let Some(c) = self.pd_config_error() {
                    return self.refuse(requested, c);
                }
                true
            }
            _ => false,
        };
        if !allowed {
            return self.refuse(requested, al_code::INVALID_STATE_CHANGE);
        }
        self.go(target);
        let code = self.error.then(|| self.status_code());
        self.set_status(code);
    }

    /// The slave application's view of its outputs: the output sync manager's buffer in OP (and
    /// not after a watchdog expiry), zeros otherwise.
    pub fn applied_outputs(&self) -> Vec<u8> {
        let dir = &self.slot.outputs;
        let n = dir.bytes();
        if self.state != AlState::Op || self.watchdog_expired || n == 0 {
            return vec![0; n];
        }
        let sm = self.sm(dir.sm_index);
        let s = sm.start as usize;
        self.mem
            .get(s..s + n)
            .map(|b| b.to_vec())
            .unwrap_or_else(|| vec![0; n])
    }

    /// The application writes its inputs into the input sync manager's buffer (SAFE-OP and OP).
    pub fn set_inputs(&mut self, image: &[u8]) {
        if self.state < AlState::SafeOp {
            return;
        }
        let dir = &self.slot.inputs;
        let sm = self.sm(dir.sm_index);
        let s = sm.start as usize;
        let n = image.len().min(dir.bytes());
        if s + n <= MEMORY_BYTES {
            self.mem[s..s + n].copy_from_slice(&image[..n]);
        }
    }

    /// The process-data watchdog time (registers 0x0400, 0x0420: (divider + 2) · 40 ns · ticks).
    pub fn watchdog_time(&self) -> Duration {
        let div = get16(&self.mem, REG_WD_DIVIDER) as u64;
        let ticks = get16(&self.mem, REG_WD_PD) as u64;
        Duration::from_nanos((div + 2) * 40 * ticks)
    }

    /// Advances the ESC's own time: the sync-manager watchdog.
    pub fn tick(&mut self, now: Duration) {
        if self.state != AlState::Op || self.watchdog_expired {
            return;
        }
        let dir = &self.slot.outputs;
        if dir.bits == 0 {
            return;
        }
        let sm = self.sm(dir.sm_index);
        if sm.control & 0x40 == 0 || get16(&self.mem, REG_WD_PD) == 0 {
            return;
        }
        let Some(last) = self.last_output_write else {
            // OP entered without a write yet: the watchdog starts now
            self.last_output_write = Some(now);
            return;
        };
        let idle = now.saturating_sub(last);
        if idle > self.watchdog_time() {
            self.watchdog_expired = true;
            self.mem[REG_WD_STATUS as usize] = 0;
            self.mem[REG_WD_COUNTER as usize] = self.mem[REG_WD_COUNTER as usize].wrapping_add(1);
            self.events.push(Event::WatchdogExpired {
                since_last_write: idle,
            });
            self.go(AlState::SafeOp);
            self.set_status(Some(al_code::SM_WATCHDOG));
        }
    }

    /// Fault injection: the SubDevice leaves OP by itself (SAFE-OP + error, code 0x0001).
    pub fn force_out_of_op(&mut self) {
        if self.state == AlState::Op {
            self.go(AlState::SafeOp);
        }
        self.set_status(Some(al_code::UNSPECIFIED));
    }
}
