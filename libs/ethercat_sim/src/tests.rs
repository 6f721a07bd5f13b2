//! Frames fed to the segment directly (no socket), checked the way a MainDevice checks the reply.

use crate::esc::{al_code, AlState};
use crate::rig::Rig;
use crate::segment::{cmd, Ignored, Segment};
use limbact_ethercat_layout::BusLayout;
use limbact_hydraulics::PlantParams;
use std::time::Duration;

fn reference_bus() -> BusLayout {
    let file = limbact_params::ParamsFile::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../params/joint_driver.yaml"
    ))
    .unwrap();
    BusLayout::from_params_file(&file, "/joint_driver").unwrap()
}

struct Dg {
    command: u8,
    adp: u16,
    ado: u16,
    data: Vec<u8>,
}

fn dg(command: u8, adp: u16, ado: u16, data: &[u8]) -> Dg {
    Dg {
        command,
        adp,
        ado,
        data: data.to_vec(),
    }
}

fn logical(command: u8, address: u32, data: &[u8]) -> Dg {
    Dg {
        command,
        adp: address as u16,
        ado: (address >> 16) as u16,
        data: data.to_vec(),
    }
}

fn frame(dgs: &[Dg]) -> Vec<u8> {
    let mut f = vec![0xFF; 6];
    f.extend_from_slice(&[0x10; 6]);
    f.extend_from_slice(&0x88A4u16.to_be_bytes());
    let mut body = Vec::new();
    for (i, d) in dgs.iter().enumerate() {
        body.push(d.command);
        body.push(i as u8);
        body.extend_from_slice(&d.adp.to_le_bytes());
        body.extend_from_slice(&d.ado.to_le_bytes());
        let more = if i + 1 < dgs.len() { 0x8000 } else { 0 };
        body.extend_from_slice(&(d.data.len() as u16 | more).to_le_bytes());
        body.extend_from_slice(&[0, 0]);
        body.extend_from_slice(&d.data);
        body.extend_from_slice(&[0, 0]);
    }
    f.extend_from_slice(&(body.len() as u16 | 0x1000).to_le_bytes());
    f.extend_from_slice(&body);
    f
}

/// (command, index, adp, data, wkc) of each datagram of a reply
fn parse(reply: &[u8]) -> Vec<(u8, u8, u16, Vec<u8>, u16)> {
    let mut out = Vec::new();
    let mut at = 16;
    loop {
        let len = u16::from_le_bytes([reply[at + 6], reply[at + 7]]);
        let n = (len & 0x7FF) as usize;
        let data = reply[at + 10..at + 10 + n].to_vec();
        let wkc = u16::from_le_bytes([reply[at + 10 + n], reply[at + 11 + n]]);
        out.push((
            reply[at],
            reply[at + 1],
            u16::from_le_bytes([reply[at + 2], reply[at + 3]]),
            data,
            wkc,
        ));
        at += 12 + n;
        if len & 0x8000 == 0 {
            return out;
        }
    }
}

fn one(seg: &mut Segment, d: Dg, t_ms: u64) -> (Vec<u8>, u16) {
    let reply = seg
        .handle_frame(&frame(&[d]), Duration::from_millis(t_ms))
        .unwrap();
    let p = parse(&reply);
    (p[0].3.clone(), p[0].4)
}

fn addressed(seg: &mut Segment) {
    for i in 0..seg.escs.len() as u16 {
        let (_, wkc) = one(
            seg,
            dg(
                cmd::APWR,
                0u16.wrapping_sub(i),
                0x0010,
                &(0x1000 + i).to_le_bytes(),
            ),
            0,
        );
        assert_eq!(wkc, 1);
    }
}

fn sii_read(seg: &mut Segment, station: u16, word: u16) -> [u8; 4] {
    let mut cmdbuf = vec![0x00, 0x01];
    cmdbuf.extend_from_slice(&(word as u32).to_le_bytes());
    one(seg, dg(cmd::FPWR, station, 0x0502, &cmdbuf), 0);
    let (status, _) = one(seg, dg(cmd::FPRD, station, 0x0502, &[0, 0]), 0);
    assert_eq!(status[1] & 0x80, 0, "not busy");
    let (d, wkc) = one(seg, dg(cmd::FPRD, station, 0x0508, &[0; 4]), 0);
    assert_eq!(wkc, 1);
    [d[0], d[1], d[2], d[3]]
}

fn al(seg: &mut Segment, station: u16, state: u16) -> (u16, u16) {
    one(seg, dg(cmd::FPWR, station, 0x0120, &state.to_le_bytes()), 0);
    let (s, _) = one(seg, dg(cmd::FPRD, station, 0x0130, &[0; 6]), 0);
    (
        u16::from_le_bytes([s[0], s[1]]),
        u16::from_le_bytes([s[4], s[5]]),
    )
}

/// Writes SM and FMMU registers the way a MainDevice does, at logical addresses from `log`.
fn configure_pd(seg: &mut Segment, log: &mut u32) -> Vec<(usize, u32, u32)> {
    let mut maps = Vec::new();
    for i in 0..seg.escs.len() {
        let station = 0x1000 + i as u16;
        let slot = seg.escs[i].slot.clone();
        let mut fmmu_n = 0u16;
        for (dirn, write) in [(&slot.outputs, true), (&slot.inputs, false)] {
            if dirn.bits == 0 {
                continue;
            }
            let len = dirn.bytes() as u16;
            let ctrl = if write { 0x64 } else { 0x20 };
            let mut sm = dirn.sm_start.to_le_bytes().to_vec();
            sm.extend_from_slice(&len.to_le_bytes());
            sm.extend_from_slice(&[ctrl, 0, 1, 0]);
            one(
                seg,
                dg(cmd::FPWR, station, 0x0800 + 8 * dirn.sm_index as u16, &sm),
                0,
            );
            let mut f = log.to_le_bytes().to_vec();
            f.extend_from_slice(&len.to_le_bytes());
            f.push(0);
            f.push(7);
            f.extend_from_slice(&dirn.sm_start.to_le_bytes());
            f.push(0);
            f.push(if write { 2 } else { 1 });
            f.extend_from_slice(&[1, 0, 0, 0]);
            one(seg, dg(cmd::FPWR, station, 0x0600 + 16 * fmmu_n, &f), 0);
            maps.push((i, *log, len as u32));
            *log += len as u32;
            fmmu_n += 1;
        }
    }
    maps
}

fn to_op(seg: &mut Segment) -> u32 {
    addressed(seg);
    let mut log = 0;
    for i in 0..seg.escs.len() as u16 {
        assert_eq!(al(seg, 0x1000 + i, 2).0, 2);
    }
    configure_pd(seg, &mut log);
    for i in 0..seg.escs.len() as u16 {
        assert_eq!(al(seg, 0x1000 + i, 4), (4, 0), "slot {i} to SAFE-OP");
        assert_eq!(al(seg, 0x1000 + i, 8), (8, 0), "slot {i} to OP");
    }
    log
}

#[test]
fn broadcast_read_counts_the_subdevices() {
    let mut seg = Segment::new(&reference_bus());
    let (data, wkc) = one(&mut seg, dg(cmd::BRD, 0, 0x0000, &[0]), 0);
    assert_eq!(wkc, 6);
    assert_eq!(data, vec![0x11]);
}

#[test]
fn auto_increment_and_configured_addressing() {
    let mut seg = Segment::new(&reference_bus());
    // APRD at position 2 (ADP = -2): answered by the third SubDevice, ADP incremented by all six
    let reply = seg
        .handle_frame(
            &frame(&[dg(cmd::APRD, 0xFFFE, 0x0000, &[0])]),
            Duration::ZERO,
        )
        .unwrap();
    let p = parse(&reply);
    assert_eq!(p[0].4, 1);
    assert_eq!(p[0].2, 0xFFFEu16.wrapping_add(6));
    addressed(&mut seg);
    let (d, wkc) = one(&mut seg, dg(cmd::FPRD, 0x1003, 0x0010, &[0, 0]), 0);
    assert_eq!((d, wkc), (vec![0x03, 0x10], 1));
    let (_, wkc) = one(&mut seg, dg(cmd::FPRD, 0x2000, 0x0010, &[0, 0]), 0);
    assert_eq!(wkc, 0, "nobody at 0x2000");
    // read-only registers keep their value
    one(&mut seg, dg(cmd::BWR, 0, 0x0000, &[0x55]), 0);
    let (d, _) = one(&mut seg, dg(cmd::FPRD, 0x1000, 0x0000, &[0]), 0);
    assert_eq!(d, vec![0x11]);
    // DL status of the first SubDevice: port 0 link and communication
    let (d, _) = one(&mut seg, dg(cmd::FPRD, 0x1000, 0x0110, &[0, 0]), 0);
    let dl = u16::from_le_bytes([d[0], d[1]]);
    assert!(dl & 0x0010 != 0 && dl & 0x0200 != 0, "{dl:#06x}");
}

#[test]
fn sii_holds_identity_and_categories() {
    let bus = reference_bus();
    let mut seg = Segment::new(&bus);
    addressed(&mut seg);
    for (i, slot) in bus.slots.iter().enumerate() {
        let st = 0x1000 + i as u16;
        assert_eq!(u32::from_le_bytes(sii_read(&mut seg, st, 0x08)), 2);
        assert_eq!(
            u32::from_le_bytes(sii_read(&mut seg, st, 0x0A)),
            slot.identity.product_id
        );
    }
    // first category of the valve terminal is STRINGS (10), its first string "EL4132"
    let c = sii_read(&mut seg, 0x1001, 0x40);
    assert_eq!(u16::from_le_bytes([c[0], c[1]]), 10);
    let s = sii_read(&mut seg, 0x1001, 0x42);
    assert_eq!(s[0], 2, "two strings");
    assert_eq!(s[1] as usize, "EL4132".len());
    assert_eq!(&s[2..4], b"EL");
    // checksum word 7 matches CRC-8 of words 0..6
    let img = &seg.escs[1].sii;
    assert_eq!(img[14], crate::sii::crc8(&img[..14]));
}

#[test]
fn al_state_machine_refuses_bad_transitions_with_codes() {
    let mut seg = Segment::new(&reference_bus());
    addressed(&mut seg);
    // INIT -> SAFE-OP: invalid state change, error flag set
    assert_eq!(
        al(&mut seg, 0x1001, 4),
        (0x11, al_code::INVALID_STATE_CHANGE)
    );
    // without acknowledge a higher state is not accepted
    assert_eq!(
        al(&mut seg, 0x1001, 2),
        (0x11, al_code::INVALID_STATE_CHANGE)
    );
    // with acknowledge: PRE-OP, error cleared
    assert_eq!(al(&mut seg, 0x1001, 0x12), (2, 0));
    // PRE-OP -> SAFE-OP with no output sync manager configured: invalid output configuration
    assert_eq!(
        al(&mut seg, 0x1001, 4),
        (0x12, al_code::INVALID_OUTPUT_CONFIG)
    );
    assert_eq!(al(&mut seg, 0x1003, 2), (2, 0));
    assert_eq!(
        al(&mut seg, 0x1003, 4),
        (0x12, al_code::INVALID_INPUT_CONFIG)
    );
    assert_eq!(al(&mut seg, 0x1001, 3).1, al_code::BOOTSTRAP_NOT_SUPPORTED);
    // the coupler has no process data: straight through
    assert_eq!(al(&mut seg, 0x1000, 2), (2, 0));
    assert_eq!(al(&mut seg, 0x1000, 4), (4, 0));
    assert_eq!(al(&mut seg, 0x1000, 8), (8, 0));
    assert_eq!(al(&mut seg, 0x1000, 1), (1, 0));
}

#[test]
fn process_data_through_fmmus_with_working_counter() {
    let bus = reference_bus();
    let mut seg = Segment::new(&bus);
    let mut rig = Rig::new(&bus, PlantParams::default(), 1e-3).unwrap();
    let total = to_op(&mut seg);
    // outputs: 4 (EL4132) + 1 (EL2004); inputs: 6 + 6 + 12
    assert_eq!(total, 4 + 1 + 6 + 6 + 12);
    rig.step(&mut seg).unwrap();
    let mut out = vec![0u8; total as usize];
    out[0..2].copy_from_slice(&16384i16.to_le_bytes()); // 5 V
    out[4] = 1; // enable
    let (data, wkc) = one(&mut seg, logical(cmd::LRW, 0, &out), 1);
    // 2 SubDevices written (2 each), 3 read (1 each)
    assert_eq!(wkc, 2 * 2 + 3);
    let (u, en) = rig.outputs(&seg);
    assert!((u - 5.0).abs() < 1e-3 && en, "{u} {en}");
    // the inputs carry the plant: supply pressure 70 bar on the supply terminal (status byte at 11, value at 12)
    let supply = i16::from_le_bytes([data[12], data[13]]);
    let expect = (7.0e6f64 / 305.18509475997803).round() as i16;
    assert_eq!(supply, expect);
    // encoders at q = 0: 32768
    let q_act = u32::from_le_bytes([data[19], data[20], data[21], data[22]]);
    assert_eq!(q_act, 32768);
    // LRD reads inputs only: 3
    let (_, wkc) = one(&mut seg, logical(cmd::LRD, 0, &out), 2);
    assert_eq!(wkc, 3);
    let (_, wkc) = one(&mut seg, logical(cmd::LWR, 0, &out), 2);
    assert_eq!(wkc, 2);
    // outside every FMMU: nobody
    let (_, wkc) = one(&mut seg, logical(cmd::LRW, 0x10000, &out), 2);
    assert_eq!(wkc, 0);
}

#[test]
fn bit_mapped_fmmu_like_soem_maps_small_terminals() {
    let bus = reference_bus();
    let mut seg = Segment::new(&bus);
    addressed(&mut seg);
    al(&mut seg, 0x1002, 2);
    // SM0 of the EL2004 at 0x0F00, 1 byte; FMMU: logical byte 7 bits 4..7 -> phys 0x0F00 bits 0..3
    one(
        &mut seg,
        dg(
            cmd::FPWR,
            0x1002,
            0x0800,
            &[0x00, 0x0F, 1, 0, 0x44, 0, 1, 0],
        ),
        0,
    );
    one(
        &mut seg,
        dg(
            cmd::FPWR,
            0x1002,
            0x0600,
            &[7, 0, 0, 0, 1, 0, 4, 7, 0x00, 0x0F, 0, 2, 1, 0, 0, 0],
        ),
        0,
    );
    assert_eq!(al(&mut seg, 0x1002, 4), (4, 0));
    assert_eq!(al(&mut seg, 0x1002, 8), (8, 0));
    let mut out = vec![0u8; 8];
    out[7] = 0x10 | 0x0F; // channel 1 on; low nibble belongs to someone else
    let (_, wkc) = one(&mut seg, logical(cmd::LWR, 0, &out), 1);
    assert_eq!(wkc, 1);
    assert_eq!(seg.escs[2].applied_outputs(), vec![0x01]);
}

#[test]
fn watchdog_zeroes_outputs_when_the_maindevice_stops_writing() {
    let bus = reference_bus();
    let mut seg = Segment::new(&bus);
    let mut rig = Rig::new(&bus, PlantParams::default(), 1e-3).unwrap();
    let total = to_op(&mut seg) as usize;
    let mut out = vec![0u8; total];
    out[0..2].copy_from_slice(&16384i16.to_le_bytes());
    out[4] = 1;
    one(&mut seg, logical(cmd::LRW, 0, &out), 10);
    seg.tick(Duration::from_millis(10));
    seg.tick(Duration::from_millis(100));
    assert_eq!(seg.escs[1].state(), AlState::Op, "within 100 ms");
    assert!(rig.outputs(&seg).1);
    seg.tick(Duration::from_millis(111));
    assert_eq!(seg.escs[1].state(), AlState::SafeOp);
    assert_eq!(seg.escs[1].status_code(), al_code::SM_WATCHDOG);
    assert_eq!(rig.outputs(&seg), (0.0, false), "valve 0 V and enable off");
    rig.step(&mut seg).unwrap();
    assert_eq!(rig.last.valve_v, 0.0);
}

#[test]
fn each_frame_is_answered_once_and_faults_are_injected() {
    let mut seg = Segment::new(&reference_bus());
    let f = frame(&[dg(cmd::BRD, 0, 0, &[0])]);
    let reply = seg.handle_frame(&f, Duration::ZERO).unwrap();
    assert_ne!(reply[6..12], f[6..12], "source MAC marked");
    // the reply seen again on the same wire is not answered a second time
    assert_eq!(
        seg.handle_frame(&reply, Duration::ZERO),
        Err(Ignored::AlreadyProcessed)
    );
    seg.faults.drop_next = 2;
    assert_eq!(seg.handle_frame(&f, Duration::ZERO), Err(Ignored::Dropped));
    assert_eq!(seg.handle_frame(&f, Duration::ZERO), Err(Ignored::Dropped));
    assert!(seg.handle_frame(&f, Duration::ZERO).is_ok());
    seg.faults.silent = true;
    assert_eq!(seg.handle_frame(&f, Duration::ZERO), Err(Ignored::Dropped));
    seg.faults.silent = false;
    // a truncated frame is not answered
    assert!(matches!(
        seg.handle_frame(&f[..f.len() - 3], Duration::ZERO),
        Err(Ignored::Malformed(_))
    ));
    let mut ip = f.clone();
    ip[12] = 0x08;
    ip[13] = 0x00;
    assert_eq!(
        seg.handle_frame(&ip, Duration::ZERO),
        Err(Ignored::NotEtherCat)
    );
}

#[test]
fn corrupted_working_counter_and_forced_leave_op() {
    let mut seg = Segment::new(&reference_bus());
    let total = to_op(&mut seg) as usize;
    seg.faults.corrupt_wkc_next = 1;
    let (_, wkc) = one(&mut seg, logical(cmd::LRW, 0, &vec![0; total]), 1);
    assert_eq!(wkc, 8);
    let (_, wkc) = one(&mut seg, logical(cmd::LRW, 0, &vec![0; total]), 2);
    assert_eq!(wkc, 7);
    seg.escs[3].force_out_of_op();
    assert_eq!(seg.escs[3].state(), AlState::SafeOp);
    let (s, _) = one(&mut seg, dg(cmd::FPRD, 0x1003, 0x0130, &[0, 0]), 3);
    assert_eq!(s[0], 0x14, "SAFE-OP with error");
    // in SAFE-OP the inputs are still read: the counter does not change for LRW on an input terminal
    let (_, wkc) = one(&mut seg, logical(cmd::LRW, 0, &vec![0; total]), 3);
    assert_eq!(wkc, 7);
}

#[test]
fn multiple_datagrams_in_one_frame_and_armw() {
    let mut seg = Segment::new(&reference_bus());
    addressed(&mut seg);
    let f = frame(&[
        dg(cmd::FPRD, 0x1000, 0x0010, &[0, 0]),
        dg(cmd::BRD, 0, 0x0130, &[0, 0]),
        dg(cmd::ARMW, 0, 0x0910, &[0; 8]),
    ]);
    let reply = seg.handle_frame(&f, Duration::from_micros(1234)).unwrap();
    let p = parse(&reply);
    assert_eq!(p.len(), 3);
    assert_eq!(p[0].3, vec![0x00, 0x10]);
    assert_eq!(p[1].4, 6);
    assert_eq!(p[2].4, 6, "1 read + 5 writes");
    assert_eq!(
        u64::from_le_bytes(p[2].3.clone().try_into().unwrap()),
        1_234_000
    );
}

#[test]
fn plant_period_cost() {
    let bus = reference_bus();
    let mut seg = Segment::new(&bus);
    let mut rig = Rig::new(&bus, PlantParams::default(), 1e-3).unwrap();
    let t = std::time::Instant::now();
    for _ in 0..1000 {
        rig.step(&mut seg).unwrap();
    }
    println!("1000 plant periods: {:?}", t.elapsed());
}
