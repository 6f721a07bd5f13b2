//! The SII EEPROM image of an emulated SubDevice (ETG.1000.6 / ESC-I p.92–94; word addresses, little
//! endian): identity words, no mailbox, and the STRINGS, GENERAL, FMMU, SYNCM, TXPDO and RXPDO
//! categories built from the slot's layout.

use limbact_ethercat_layout::{Direction, Slot};

/// Size of the image in bytes (2 KiB, SII word 0x3E = 0x000F).
pub const SII_BYTES: usize = 2048;

/// Sync-manager control byte of process-data outputs: 3-buffer, ECAT writes, watchdog trigger.
pub const SM_CONTROL_OUTPUTS: u8 = 0x64;
/// Sync-manager control byte of process-data inputs: 3-buffer, ECAT reads.
pub const SM_CONTROL_INPUTS: u8 = 0x20;

const CAT_STRINGS: u16 = 10;
const CAT_GENERAL: u16 = 30;
const CAT_FMMU: u16 = 40;
const CAT_SYNCM: u16 = 41;
const CAT_TXPDO: u16 = 50;
const CAT_RXPDO: u16 = 51;
const CAT_END: u16 = 0xFFFF;

/// CRC-8 of the first 14 bytes (poly 0x07, init 0xFF, no reflection): the checksum in word 7.
pub fn crc8(bytes: &[u8]) -> u8 {
    let mut crc: u8 = 0xFF;
    for &b in bytes {
        crc ^= b;
        for _ in 0..8 {
            crc = if crc & 0x80 != 0 {
                (crc << 1) ^ 0x07
            } else {
                crc << 1
            };
        }
    }
    crc
}

fn push_category(image: &mut Vec<u8>, kind: u16, mut data: Vec<u8>) {
    if data.len() % 2 == 1 {
        data.push(0);
    }
    image.extend_from_slice(&kind.to_le_bytes());
    image.extend_from_slice(&((data.len() / 2) as u16).to_le_bytes());
    image.extend_from_slice(&data);
}

fn pdo_category(dir: &Direction) -> Vec<u8> {
    let mut d = Vec::new();
    for pdo in &dir.pdos {
        d.extend_from_slice(&pdo.index.to_le_bytes());
        d.push(pdo.entries.len() as u8);
        d.push(dir.sm_index);
        d.extend_from_slice(&[0, 0, 0, 0]); // DC sync, name index, flags
        for e in &pdo.entries {
            d.extend_from_slice(&e.index.to_le_bytes());
            d.push(e.subindex);
            d.push(0); // name index
            d.push(e.data_type.coe_code());
            d.push(e.data_type.bits() as u8);
            d.extend_from_slice(&[0, 0]);
        }
    }
    d
}

/// Builds the EEPROM image of one slot. `serial` goes into words 0x0E–0x0F.
pub fn image(slot: &Slot, serial: u32) -> Vec<u8> {
    let mut w = vec![0u8; 0x80]; // words 0x00..0x3F
                                 // word 0: PDI control 0x00 (none), ESC configuration 0x01 (device emulation: no µC needed)
    w[0] = 0x00;
    w[1] = 0x01;
    let id = slot.identity;
    let put32 = |w: &mut Vec<u8>, word: usize, v: u32| {
        w[word * 2..word * 2 + 4].copy_from_slice(&v.to_le_bytes());
    };
    put32(&mut w, 0x08, id.vendor_id);
    put32(&mut w, 0x0A, id.product_id);
    put32(&mut w, 0x0C, id.revision);
    put32(&mut w, 0x0E, serial);
    // words 0x18..0x1C: no mailbox, no protocols
    w[0x3E * 2] = 0x0F; // 2 KiB
    w[0x3F * 2] = 0x01; // version
    w[14] = crc8(&w[0..14]);

    let name = if slot.device_name.is_empty() {
        slot.name.clone()
    } else {
        slot.device_name.clone()
    };
    // STRINGS: 1 = order (device name), 2 = slot name
    let mut s = vec![2u8];
    for t in [&name, &slot.name] {
        let b = t.as_bytes();
        let n = b.len().min(255);
        s.push(n as u8);
        s.extend_from_slice(&b[..n]);
    }
    push_category(&mut w, CAT_STRINGS, s);

    let mut g = vec![0u8; 32];
    g[2] = 1; // order string
    g[3] = 2; // name string
    g[16] = 0x33; // ports 0 and 1: EBUS
    push_category(&mut w, CAT_GENERAL, g);

    let has_out = slot.outputs.bits > 0;
    let has_in = slot.inputs.bits > 0;
    if has_out || has_in {
        let mut f = Vec::new();
        if has_out {
            f.push(1);
        }
        if has_in {
            f.push(2);
        }
        while f.len() < 2 {
            f.push(0xFF);
        }
        push_category(&mut w, CAT_FMMU, f);

        let top = [
            has_out.then_some(slot.outputs.sm_index),
            has_in.then_some(slot.inputs.sm_index),
        ]
        .into_iter()
        .flatten()
        .max()
        .unwrap_or(0);
        let mut sm = Vec::new();
        for i in 0..=top {
            let (start, len, ctrl, enable, kind) = if has_out && i == slot.outputs.sm_index {
                (
                    slot.outputs.sm_start,
                    slot.outputs.bytes() as u16,
                    SM_CONTROL_OUTPUTS,
                    1u8,
                    3u8,
                )
            } else if has_in && i == slot.inputs.sm_index {
                (
                    slot.inputs.sm_start,
                    slot.inputs.bytes() as u16,
                    SM_CONTROL_INPUTS,
                    1,
                    4,
                )
            } else {
                (0, 0, 0, 0, 0)
            };
            sm.extend_from_slice(&start.to_le_bytes());
            sm.extend_from_slice(&len.to_le_bytes());
            sm.extend_from_slice(&[ctrl, 0, enable, kind]);
        }
        push_category(&mut w, CAT_SYNCM, sm);
    }
    if has_in {
        push_category(&mut w, CAT_TXPDO, pdo_category(&slot.inputs));
    }
    if has_out {
        push_category(&mut w, CAT_RXPDO, pdo_category(&slot.outputs));
    }
    w.extend_from_slice(&CAT_END.to_le_bytes());
    w.extend_from_slice(&0u16.to_le_bytes());
    w.resize(SII_BYTES.max(w.len()), 0xFF);
    w
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc8_has_the_standard_check_value() {
        // width 8, poly 0x07, init 0xFF, no reflection, no xorout (ethercrab's ECAT_CRC_ALGORITHM):
        // "123456789" gives 0xFB (computed independently; the `check: 0x80` field written in
        // ethercrab's definition is not verified by the crc crate and does not hold)
        assert_eq!(crc8(b"123456789"), 0xFB);
        assert_eq!(crc8(&[]), 0xFF);
    }
}
