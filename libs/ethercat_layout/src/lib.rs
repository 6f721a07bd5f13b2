//! The EtherCAT bus layout of one joint, read from ROS 2 parameters in the style of
//! ethercat_driver_ros2 (docs/decisions/0009-ethercat-joint-driver.md): per slot the identity
//! (vendor id, product code, revision), the PDOs of each direction with every entry (index,
//! subindex, type; gaps as `bitN`) in process-image order, and the scaling of each signal to SI
//! (read: SI = factor·raw + offset; write: raw = factor·SI + offset).
//!
//! ROS parameters cannot hold lists of maps, so an entry is one string
//! `"PDO INDEX:SUB TYPE [SIGNAL]"`, e.g. `"0x1600 0x3001:0x01 int16 valve_command_v"`.
//!
//! ```
//! let yaml = r#"
//! slots: [valve]
//! valve:
//!   name: EL4132
//!   vendor_id: 0x2
//!   product_id: 0x10243052
//!   rpdo: ["0x1600 0x3001:0x01 int16 valve_command_v"]
//!   signals: { valve_command_v: { factor: 3276.7 } }
//! "#;
//! let params: limbact_ethercat_layout::BusParams = serde_norway::from_str(yaml).unwrap();
//! let bus = limbact_ethercat_layout::BusLayout::from_params(&params).unwrap();
//! let (slot, entry) = bus.find_output("valve_command_v").unwrap();
//! assert_eq!(slot, 0);
//! assert_eq!(entry.signal.as_ref().unwrap().raw_from_si(entry.data_type, 10.0), 32767);
//! ```

use serde::Deserialize;
use std::collections::BTreeMap;

/// A PDO entry text (`PDO INDEX:SUB TYPE [SIGNAL]`) or data type that does not parse; quotes the
/// part that is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EntryError {
    #[error("'{0}' is not bitN with N in 1..=64")]
    NotBitN(String),
    #[error("'{0}': a gap is 1 to 64 bits")]
    GapBits(String),
    #[error(
        "unknown type '{0}' (bool, int8, uint8, int16, uint16, int32, uint32, int64, uint64, bitN)"
    )]
    UnknownType(String),
    #[error("'{0}' is not a number (decimal or 0x hex)")]
    NotANumber(String),
    #[error("expected 'PDO INDEX:SUB TYPE [SIGNAL]'")]
    Words,
    #[error("PDO index {0:#x} exceeds 16 bits")]
    PdoIndex(u64),
    #[error("'{0}' is not INDEX:SUB")]
    NotIndexSub(String),
    #[error("entry index {0:#x} exceeds 16 bits")]
    EntryIndex(u64),
    #[error("subindex {0:#x} exceeds 8 bits")]
    Subindex(u64),
    #[error("a gap (bitN) cannot carry a signal")]
    GapSignal,
    #[error("signal '{0}' is used twice in this slot")]
    SignalTwice(String),
    #[error("PDO {0:#06x} continues after another PDO: list a PDO's entries together")]
    PdoSplit(u16),
}

/// The `bus` group of a parameter file that does not make a layout: the file and node, and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BusFileError {
    #[error("{}: node {node}: {source}", path.display())]
    Parameters {
        path: std::path::PathBuf,
        node: String,
        #[source]
        source: limbact_params::DeserializeError,
    },
    #[error("{}: {source}", path.display())]
    Layout {
        path: std::path::PathBuf,
        #[source]
        source: Box<LayoutError>,
    },
}

/// A wrong layout, naming where it is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LayoutError {
    #[error("bus.slots is empty: the bus needs at least one slot")]
    NoSlots,
    #[error("bus.slots names '{0}', but there is no bus.{0} group")]
    MissingSlot(String),
    #[error("bus.{slot} is not in bus.slots")]
    UnlistedSlot { slot: String },
    #[error("bus.{slot}.{list}[{item}] '{text}': {reason}")]
    Entry {
        slot: String,
        list: &'static str,
        item: usize,
        text: String,
        #[source]
        reason: EntryError,
    },
    #[error("bus.{slot}.signals.{signal}: {reason}")]
    Signal {
        slot: String,
        signal: String,
        reason: String,
    },
    #[error("signal '{signal}' appears twice: bus.{first} and bus.{second}")]
    DuplicateSignal {
        signal: String,
        first: String,
        second: String,
    },
    #[error("the bus carries no {direction} signal '{signal}' (needed by the driver)")]
    MissingSignal {
        signal: String,
        direction: &'static str,
    },
    #[error("bus.{slot}: {reason}")]
    Slot { slot: String, reason: String },
}

/// Scaling of one signal (ethercat_driver_ros2 `factor`/`offset`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScaleParams {
    #[serde(default = "one")]
    pub factor: f64,
    #[serde(default)]
    pub offset: f64,
}

fn one() -> f64 {
    1.0
}

/// One slot as written in the parameter file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlotParams {
    /// the SII order string (e.g. "EL4132"); informational, the identity is what is checked
    #[serde(default)]
    pub name: String,
    pub vendor_id: u32,
    pub product_id: u32,
    /// 0 = any revision
    #[serde(default)]
    pub revision: u32,
    /// outputs (MainDevice → SubDevice)
    #[serde(default)]
    pub rpdo: Vec<String>,
    /// inputs (SubDevice → MainDevice)
    #[serde(default)]
    pub tpdo: Vec<String>,
    /// [sync-manager index, start address] of the outputs; default [2, 0x1000]
    #[serde(default)]
    pub outputs_sm: Option<Vec<u16>>,
    /// [sync-manager index, start address] of the inputs; default [3, 0x1100]
    #[serde(default)]
    pub inputs_sm: Option<Vec<u16>>,
    #[serde(default)]
    pub signals: BTreeMap<String, ScaleParams>,
}

/// The `bus` parameter group: `slots` lists the slot names in bus order (position 0 first), each
/// slot is a group of its own.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct BusParams {
    pub slots: Vec<String>,
    #[serde(flatten)]
    pub slot_params: BTreeMap<String, SlotParams>,
}

/// Data type of a PDO entry (ethercat_driver_ros2 names).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DataType {
    Bool,
    Int8,
    UInt8,
    Int16,
    UInt16,
    Int32,
    UInt32,
    Int64,
    UInt64,
    /// a gap of N bits
    Gap(u8),
}

impl DataType {
    pub fn parse(text: &str) -> Result<Self, EntryError> {
        Ok(match text {
            "bool" => Self::Bool,
            "int8" => Self::Int8,
            "uint8" => Self::UInt8,
            "int16" => Self::Int16,
            "uint16" => Self::UInt16,
            "int32" => Self::Int32,
            "uint32" => Self::UInt32,
            "int64" => Self::Int64,
            "uint64" => Self::UInt64,
            t if t.starts_with("bit") => {
                let n: u8 = t[3..]
                    .parse()
                    .map_err(|_| EntryError::NotBitN(t.to_string()))?;
                if !(1..=64).contains(&n) {
                    return Err(EntryError::GapBits(t.to_string()));
                }
                Self::Gap(n)
            }
            t => return Err(EntryError::UnknownType(t.to_string())),
        })
    }

    pub fn bits(self) -> usize {
        match self {
            Self::Bool => 1,
            Self::Int8 | Self::UInt8 => 8,
            Self::Int16 | Self::UInt16 => 16,
            Self::Int32 | Self::UInt32 => 32,
            Self::Int64 | Self::UInt64 => 64,
            Self::Gap(n) => n as usize,
        }
    }

    fn signed(self) -> bool {
        matches!(self, Self::Int8 | Self::Int16 | Self::Int32 | Self::Int64)
    }

    /// (min, max) of the raw value
    pub fn raw_range(self) -> (i128, i128) {
        let bits = self.bits() as u32;
        if self.signed() {
            (-(1i128 << (bits - 1)), (1i128 << (bits - 1)) - 1)
        } else {
            (0, (1i128 << bits) - 1)
        }
    }

    /// CoE data type code as written in the SII PDO entry (ETG.1000.6 base types).
    pub fn coe_code(self) -> u8 {
        match self {
            Self::Bool => 0x01,
            Self::Int8 => 0x02,
            Self::Int16 => 0x03,
            Self::Int32 => 0x04,
            Self::UInt8 => 0x05,
            Self::UInt16 => 0x06,
            Self::UInt32 => 0x07,
            Self::Int64 => 0x15,
            Self::UInt64 => 0x1B,
            Self::Gap(_) => 0x00,
        }
    }
}

/// Identity of a SubDevice (CoE 0x1018 / SII words 0x08–0x0D).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Identity {
    pub vendor_id: u32,
    pub product_id: u32,
    /// 0 = any
    pub revision: u32,
}

impl std::fmt::Display for Identity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "vendor {:#010x} product {:#010x} revision {:#010x}",
            self.vendor_id, self.product_id, self.revision
        )
    }
}

impl Identity {
    /// `found` matches when vendor and product are equal and the revision is equal or not asked for.
    pub fn matches(&self, found: &Identity) -> bool {
        self.vendor_id == found.vendor_id
            && self.product_id == found.product_id
            && (self.revision == 0 || self.revision == found.revision)
    }
}

/// A signal carried by an entry, with its scaling.
#[derive(Debug, Clone, PartialEq)]
pub struct Signal {
    pub name: String,
    pub factor: f64,
    pub offset: f64,
}

impl Signal {
    /// SI value of a raw input (read: factor·raw + offset).
    pub fn si_from_raw(&self, raw: i64) -> f64 {
        self.factor * raw as f64 + self.offset
    }
    /// Raw value of an SI output (write: factor·SI + offset), rounded and saturated to the type.
    pub fn raw_from_si(&self, data_type: DataType, si: f64) -> i64 {
        if data_type == DataType::Bool {
            return i64::from(si != 0.0 && si.is_finite());
        }
        let (lo, hi) = data_type.raw_range();
        let raw = (self.factor * si + self.offset).round();
        if raw.is_nan() {
            return 0;
        }
        (raw as i128).clamp(lo, hi) as i64
    }
    /// The SI value an output raw value stands for (the inverse of `raw_from_si`).
    pub fn si_from_output_raw(&self, data_type: DataType, raw: i64) -> f64 {
        if data_type == DataType::Bool {
            return raw as f64;
        }
        (raw as f64 - self.offset) / self.factor
    }
    /// The raw value an input must carry to read as `si` (the inverse of `si_from_raw`), saturated.
    pub fn raw_for_input(&self, data_type: DataType, si: f64) -> i64 {
        if data_type == DataType::Bool {
            return i64::from(si != 0.0);
        }
        let (lo, hi) = data_type.raw_range();
        let raw = ((si - self.offset) / self.factor).round();
        if raw.is_nan() {
            return 0;
        }
        (raw as i128).clamp(lo, hi) as i64
    }
}

/// One PDO entry at its place in the SubDevice's process image of one direction.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    pub index: u16,
    pub subindex: u8,
    pub data_type: DataType,
    /// bit offset from the start of the SubDevice's image of this direction
    pub bit_offset: usize,
    pub signal: Option<Signal>,
}

impl Entry {
    /// Reads the raw value (sign-extended for signed types) from the image (little endian, LSB first).
    pub fn read_raw(&self, image: &[u8]) -> Option<i64> {
        let bits = self.data_type.bits();
        if self.bit_offset + bits > image.len() * 8 {
            return None;
        }
        let mut v: u64 = 0;
        for i in 0..bits {
            let b = self.bit_offset + i;
            if image[b / 8] >> (b % 8) & 1 == 1 {
                v |= 1 << i;
            }
        }
        if self.data_type.signed() && bits < 64 && v >> (bits - 1) & 1 == 1 {
            v |= u64::MAX << bits;
        }
        Some(v as i64)
    }

    /// Writes the raw value into the image; false when the image is too short.
    pub fn write_raw(&self, image: &mut [u8], raw: i64) -> bool {
        let bits = self.data_type.bits();
        if self.bit_offset + bits > image.len() * 8 {
            return false;
        }
        let v = raw as u64;
        for i in 0..bits {
            let b = self.bit_offset + i;
            if v >> i & 1 == 1 {
                image[b / 8] |= 1 << (b % 8);
            } else {
                image[b / 8] &= !(1 << (b % 8));
            }
        }
        true
    }
}

/// One PDO (0x16xx outputs, 0x1Axx inputs) and its entries.
#[derive(Debug, Clone, PartialEq)]
pub struct Pdo {
    pub index: u16,
    pub entries: Vec<Entry>,
}

/// The PDOs of one direction of one SubDevice and the sync manager that carries them.
#[derive(Debug, Clone, PartialEq)]
pub struct Direction {
    pub sm_index: u8,
    pub sm_start: u16,
    pub pdos: Vec<Pdo>,
    pub bits: usize,
}

impl Direction {
    pub fn bytes(&self) -> usize {
        self.bits.div_ceil(8)
    }
    pub fn entries(&self) -> impl Iterator<Item = &Entry> {
        self.pdos.iter().flat_map(|p| p.entries.iter())
    }
    pub fn find(&self, signal: &str) -> Option<&Entry> {
        self.entries()
            .find(|e| e.signal.as_ref().is_some_and(|s| s.name == signal))
    }
}

/// One SubDevice of the bus.
#[derive(Debug, Clone, PartialEq)]
pub struct Slot {
    pub name: String,
    /// position on the bus (0 = first after the MainDevice)
    pub position: u16,
    /// SII order string, e.g. "EL4132"
    pub device_name: String,
    pub identity: Identity,
    pub outputs: Direction,
    pub inputs: Direction,
}

/// The whole bus, checked.
#[derive(Debug, Clone, PartialEq)]
pub struct BusLayout {
    pub slots: Vec<Slot>,
}

fn parse_u(text: &str) -> Result<u64, EntryError> {
    let t = text.trim();
    let r = if let Some(h) = t.strip_prefix("0x").or_else(|| t.strip_prefix("0X")) {
        u64::from_str_radix(h, 16)
    } else {
        t.parse()
    };
    r.map_err(|_| EntryError::NotANumber(t.to_string()))
}

/// A parsed PDO entry text: PDO index, entry index, subindex, type and signal name.
type EntryText = (u16, u16, u8, DataType, Option<String>);

fn parse_entry_text(text: &str) -> Result<EntryText, EntryError> {
    let words: Vec<&str> = text.split_whitespace().collect();
    if !(3..=4).contains(&words.len()) {
        return Err(EntryError::Words);
    }
    let pdo = parse_u(words[0])?;
    let pdo = u16::try_from(pdo).map_err(|_| EntryError::PdoIndex(pdo))?;
    let (idx, sub) = words[1]
        .split_once(':')
        .ok_or_else(|| EntryError::NotIndexSub(words[1].to_string()))?;
    let idx = parse_u(idx)?;
    let idx = u16::try_from(idx).map_err(|_| EntryError::EntryIndex(idx))?;
    let sub = parse_u(sub)?;
    let sub = u8::try_from(sub).map_err(|_| EntryError::Subindex(sub))?;
    let data_type = DataType::parse(words[2])?;
    let signal = words.get(3).map(|s| s.to_string());
    if matches!(data_type, DataType::Gap(_)) && signal.is_some() {
        return Err(EntryError::GapSignal);
    }
    Ok((pdo, idx, sub, data_type, signal))
}

fn sm_of(
    slot: &str,
    given: &Option<Vec<u16>>,
    default: (u8, u16),
    what: &str,
) -> Result<(u8, u16), LayoutError> {
    match given {
        None => Ok(default),
        Some(v) if v.len() == 2 && v[0] < 16 => Ok((v[0] as u8, v[1])),
        Some(v) => Err(LayoutError::Slot {
            slot: slot.into(),
            reason: format!("{what} must be [sync-manager index 0..15, start address], got {v:?}"),
        }),
    }
}

fn direction(
    slot: &str,
    list: &'static str,
    texts: &[String],
    signals: &BTreeMap<String, ScaleParams>,
    used: &mut Vec<String>,
    sm: (u8, u16),
) -> Result<Direction, LayoutError> {
    let mut pdos: Vec<Pdo> = Vec::new();
    let mut bit = 0usize;
    for (item, text) in texts.iter().enumerate() {
        let err = |reason: EntryError| LayoutError::Entry {
            slot: slot.into(),
            list,
            item,
            text: text.clone(),
            reason,
        };
        let (pdo, index, subindex, data_type, signal) = parse_entry_text(text).map_err(err)?;
        let signal = match signal {
            None => None,
            Some(name) => {
                let scale = signals.get(&name).copied().unwrap_or(ScaleParams {
                    factor: 1.0,
                    offset: 0.0,
                });
                if !(scale.factor.is_finite() && scale.factor != 0.0 && scale.offset.is_finite()) {
                    return Err(LayoutError::Signal {
                        slot: slot.into(),
                        signal: name,
                        reason: "factor must be finite and non-zero, offset finite".into(),
                    });
                }
                if used.contains(&name) {
                    return Err(err(EntryError::SignalTwice(name)));
                }
                used.push(name.clone());
                Some(Signal {
                    name,
                    factor: scale.factor,
                    offset: scale.offset,
                })
            }
        };
        let entry = Entry {
            index,
            subindex,
            data_type,
            bit_offset: bit,
            signal,
        };
        bit += data_type.bits();
        match pdos.last_mut() {
            Some(p) if p.index == pdo => p.entries.push(entry),
            _ => {
                if pdos.iter().any(|p| p.index == pdo) {
                    return Err(err(EntryError::PdoSplit(pdo)));
                }
                pdos.push(Pdo {
                    index: pdo,
                    entries: vec![entry],
                })
            }
        }
    }
    Ok(Direction {
        sm_index: sm.0,
        sm_start: sm.1,
        pdos,
        bits: bit,
    })
}

impl BusLayout {
    /// Checks the parameters and lays out every slot's process image.
    pub fn from_params(params: &BusParams) -> Result<Self, LayoutError> {
        if params.slots.is_empty() {
            return Err(LayoutError::NoSlots);
        }
        for name in params.slot_params.keys() {
            if !params.slots.contains(name) {
                return Err(LayoutError::UnlistedSlot { slot: name.clone() });
            }
        }
        let mut slots = Vec::new();
        for (position, name) in params.slots.iter().enumerate() {
            let p = params
                .slot_params
                .get(name)
                .ok_or_else(|| LayoutError::MissingSlot(name.clone()))?;
            let mut used = Vec::new();
            let out_sm = sm_of(name, &p.outputs_sm, (2, 0x1000), "outputs_sm")?;
            let in_sm = sm_of(name, &p.inputs_sm, (3, 0x1100), "inputs_sm")?;
            let outputs = direction(name, "rpdo", &p.rpdo, &p.signals, &mut used, out_sm)?;
            let inputs = direction(name, "tpdo", &p.tpdo, &p.signals, &mut used, in_sm)?;
            for (entry, index) in outputs.pdos.iter().map(|p| (p.index, "rpdo")) {
                if !(0x1600..=0x17FF).contains(&entry) {
                    return Err(LayoutError::Slot {
                        slot: name.clone(),
                        reason: format!(
                            "{index} PDO {entry:#06x} is not an RxPDO (0x1600..0x17FF)"
                        ),
                    });
                }
            }
            for (entry, index) in inputs.pdos.iter().map(|p| (p.index, "tpdo")) {
                if !(0x1A00..=0x1BFF).contains(&entry) {
                    return Err(LayoutError::Slot {
                        slot: name.clone(),
                        reason: format!("{index} PDO {entry:#06x} is not a TxPDO (0x1A00..0x1BFF)"),
                    });
                }
            }
            if !outputs.pdos.is_empty() && !inputs.pdos.is_empty() && out_sm.0 == in_sm.0 {
                return Err(LayoutError::Slot {
                    slot: name.clone(),
                    reason: format!("outputs and inputs on the same sync manager {}", out_sm.0),
                });
            }
            for s in p.signals.keys() {
                if !used.contains(s) {
                    return Err(LayoutError::Signal {
                        slot: name.clone(),
                        signal: s.clone(),
                        reason: "scaling given for a signal no entry carries".into(),
                    });
                }
            }
            slots.push(Slot {
                name: name.clone(),
                position: position as u16,
                device_name: p.name.clone(),
                identity: Identity {
                    vendor_id: p.vendor_id,
                    product_id: p.product_id,
                    revision: p.revision,
                },
                outputs,
                inputs,
            });
        }
        let bus = Self { slots };
        // one name, one place on the whole bus
        let mut seen: BTreeMap<String, String> = BTreeMap::new();
        for slot in &bus.slots {
            for e in slot.outputs.entries().chain(slot.inputs.entries()) {
                if let Some(s) = &e.signal {
                    if let Some(first) = seen.insert(s.name.clone(), slot.name.clone()) {
                        return Err(LayoutError::DuplicateSignal {
                            signal: s.name.clone(),
                            first,
                            second: slot.name.clone(),
                        });
                    }
                }
            }
        }
        Ok(bus)
    }

    /// Reads the `bus` group of `node` from a ROS 2 parameter file.
    pub fn from_params_file(
        file: &limbact_params::ParamsFile,
        node: &str,
    ) -> Result<Self, BusFileError> {
        #[derive(Deserialize)]
        struct Node {
            bus: BusParams,
        }
        let mapping = file.for_node(node);
        let mut only_bus = serde_norway::Mapping::new();
        if let Some(bus) = mapping.get("bus") {
            only_bus.insert("bus".into(), bus.clone());
        }
        let n: Node = limbact_params::deserialize_mapping(only_bus).map_err(|source| {
            BusFileError::Parameters {
                path: file.path().to_path_buf(),
                node: node.to_string(),
                source,
            }
        })?;
        Self::from_params(&n.bus).map_err(|source| BusFileError::Layout {
            path: file.path().to_path_buf(),
            source: Box::new(source),
        })
    }

    /// The slot index and entry of an output signal.
    pub fn find_output(&self, signal: &str) -> Option<(usize, &Entry)> {
        self.slots
            .iter()
            .enumerate()
            .find_map(|(i, s)| s.outputs.find(signal).map(|e| (i, e)))
    }

    /// The slot index and entry of an input signal.
    pub fn find_input(&self, signal: &str) -> Option<(usize, &Entry)> {
        self.slots
            .iter()
            .enumerate()
            .find_map(|(i, s)| s.inputs.find(signal).map(|e| (i, e)))
    }

    /// Refuses a bus that lacks one of the named signals in the given direction.
    pub fn require(&self, outputs: &[&str], inputs: &[&str]) -> Result<(), LayoutError> {
        for s in outputs {
            if self.find_output(s).is_none() {
                return Err(LayoutError::MissingSignal {
                    signal: s.to_string(),
                    direction: "output (rpdo)",
                });
            }
        }
        for s in inputs {
            if self.find_input(s).is_none() {
                return Err(LayoutError::MissingSignal {
                    signal: s.to_string(),
                    direction: "input (tpdo)",
                });
            }
        }
        Ok(())
    }
}

/// The signals the joint driver reads and writes (decision 0009).
pub mod joint {
    pub const VALVE_COMMAND_V: &str = "valve_command_v";
    pub const VALVE_ENABLE: &str = "valve_enable";
    pub const CHAMBER_A_PA: &str = "chamber_a_pa";
    pub const CHAMBER_B_PA: &str = "chamber_b_pa";
    pub const SUPPLY_PA: &str = "supply_pa";
    pub const SPOOL_M: &str = "spool_m";
    pub const Q_ACT_RAD: &str = "q_act_rad";
    pub const Q_LOAD_RAD: &str = "q_load_rad";
    pub const OUTPUTS: &[&str] = &[VALVE_COMMAND_V, VALVE_ENABLE];
    pub const INPUTS: &[&str] = &[CHAMBER_A_PA, CHAMBER_B_PA, SUPPLY_PA, Q_ACT_RAD, Q_LOAD_RAD];
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reference() -> BusLayout {
        let file = limbact_params::ParamsFile::load(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../params/joint_driver.yaml"
        ))
        .unwrap();
        BusLayout::from_params_file(&file, "/elbow/joint_driver").unwrap()
    }

    fn bus(yaml: &str) -> Result<BusLayout, LayoutError> {
        let p: BusParams = serde_norway::from_str(yaml).unwrap();
        BusLayout::from_params(&p)
    }

    #[test]
    fn reference_rig_has_every_signal_and_the_terminals_image_sizes() {
        let b = reference();
        b.require(joint::OUTPUTS, joint::INPUTS).unwrap();
        assert!(b.find_input(joint::SPOOL_M).is_some());
        let sizes: Vec<(usize, usize)> = b
            .slots
            .iter()
            .map(|s| (s.outputs.bytes(), s.inputs.bytes()))
            .collect();
        // EK1100, EL4132 (2×INT16), EL2004 (4 bits), EL3102 ×2 (2×(U8+INT16)), EL5002 (2×6 bytes)
        assert_eq!(sizes, vec![(0, 0), (4, 0), (1, 0), (0, 6), (0, 6), (0, 12)]);
        assert_eq!(b.slots[2].outputs.sm_index, 0);
        assert_eq!(b.slots[2].outputs.sm_start, 0x0F00);
    }

    #[test]
    fn scaling_both_ways() {
        let b = reference();
        let (_, valve) = b.find_output(joint::VALVE_COMMAND_V).unwrap();
        let s = valve.signal.as_ref().unwrap();
        assert_eq!(s.raw_from_si(valve.data_type, 10.0), 32767);
        assert_eq!(s.raw_from_si(valve.data_type, -10.0), -32767);
        assert_eq!(s.raw_from_si(valve.data_type, 0.0), 0);
        assert_eq!(s.raw_from_si(valve.data_type, 50.0), 32767, "saturates");
        assert_eq!(s.raw_from_si(valve.data_type, f64::NAN), 0);
        let (_, pa) = b.find_input(joint::CHAMBER_A_PA).unwrap();
        let s = pa.signal.as_ref().unwrap();
        for p in [0.0, 3.5e6, 7.0e6, 1.0e7] {
            let raw = s.raw_for_input(pa.data_type, p);
            assert!((s.si_from_raw(raw) - p).abs() <= s.factor / 2.0 + 1e-6);
        }
        assert!((s.si_from_raw(32767) - 1.0e7).abs() < 1.0, "10 V = 100 bar");
        let (_, q) = b.find_input(joint::Q_LOAD_RAD).unwrap();
        let s = q.signal.as_ref().unwrap();
        assert_eq!(s.raw_for_input(q.data_type, 0.0), 32768);
        assert!((s.si_from_raw(32768)).abs() < 1e-12);
        let res = 2.0 * std::f64::consts::PI / 65536.0;
        assert!((s.si_from_raw(32768 + 100) - 100.0 * res).abs() < 1e-12);
    }

    #[test]
    fn entries_read_and_write_at_their_bits() {
        let b = reference();
        let mut image = vec![0u8; 12];
        let enc = &b.slots[5].inputs;
        let (_, q) = b.find_input(joint::Q_LOAD_RAD).unwrap();
        assert_eq!(
            q.bit_offset,
            48 + 16,
            "second channel's counter after 6 bytes + 16 status bits"
        );
        assert!(q.write_raw(&mut image, 0x1234_5678));
        assert_eq!(&image[8..12], &[0x78, 0x56, 0x34, 0x12]);
        assert_eq!(q.read_raw(&image), Some(0x1234_5678));
        assert_eq!(enc.bytes(), 12);
        let int16 = Entry {
            index: 0x3101,
            subindex: 2,
            data_type: DataType::Int16,
            bit_offset: 8,
            signal: None,
        };
        let mut img = vec![0u8; 3];
        int16.write_raw(&mut img, -2);
        assert_eq!(img, vec![0, 0xFE, 0xFF]);
        assert_eq!(int16.read_raw(&img), Some(-2));
        assert_eq!(int16.read_raw(&img[..2]), None, "short image refused");
        let bit = Entry {
            index: 0x7010,
            subindex: 1,
            data_type: DataType::Bool,
            bit_offset: 1,
            signal: None,
        };
        let mut one = [0u8];
        bit.write_raw(&mut one, 1);
        assert_eq!(one, [2]);
    }

    #[test]
    fn bad_layouts_are_refused_naming_slot_and_entry() {
        let e = bus(
            "slots: [a]\na: {vendor_id: 2, product_id: 1, rpdo: [\"0x1600 0x3001:0x01 int12 u\"]}",
        )
        .unwrap_err();
        let t = e.to_string();
        assert!(t.contains("bus.a.rpdo[0]") && t.contains("int12"), "{t}");
        let e = bus(
            "slots: [a]\na: {vendor_id: 2, product_id: 1, tpdo: [\"0x1A00 0x6000:01 bit3 x\"]}",
        )
        .unwrap_err();
        assert!(e.to_string().contains("gap"), "{e}");
        let e = bus("slots: [a, b]\na: {vendor_id: 2, product_id: 1}").unwrap_err();
        assert_eq!(e, LayoutError::MissingSlot("b".into()));
        let e = bus(
            "slots: [a, b]\na: {vendor_id: 2, product_id: 1, tpdo: [\"0x1A00 0x6000:1 int16 x\"]}\nb: {vendor_id: 2, product_id: 1, tpdo: [\"0x1A00 0x6000:1 int16 x\"]}",
        )
        .unwrap_err();
        assert!(matches!(e, LayoutError::DuplicateSignal { .. }), "{e}");
        let e = bus(
            "slots: [a]\na: {vendor_id: 2, product_id: 1, tpdo: [\"0x1600 0x6000:1 int16 x\"]}",
        )
        .unwrap_err();
        assert!(
            e.to_string().contains("bus.a") && e.to_string().contains("TxPDO"),
            "{e}"
        );
        let e = bus("slots: [a]\na: {vendor_id: 2, product_id: 1, tpdo: [\"0x1A00 0x6000:1 int16 x\"], signals: {x: {factor: 0}}}")
            .unwrap_err();
        assert!(e.to_string().contains("bus.a.signals.x"), "{e}");
        let e = bus("slots: [a]\na: {vendor_id: 2, product_id: 1, signals: {y: {factor: 2}}}")
            .unwrap_err();
        assert!(e.to_string().contains("no entry carries"), "{e}");
        let ok = bus(
            "slots: [a]\na: {vendor_id: 2, product_id: 1, tpdo: [\"0x1A00 0x6000:1 int16 x\"]}",
        )
        .unwrap();
        let e = ok.require(&["valve_command_v"], &[]).unwrap_err();
        assert!(e.to_string().contains("valve_command_v"), "{e}");
    }

    #[test]
    fn identity_revision_zero_matches_any() {
        let want = Identity {
            vendor_id: 2,
            product_id: 0x10243052,
            revision: 0,
        };
        let found = Identity {
            revision: 0x03FD0000,
            ..want
        };
        assert!(want.matches(&found));
        assert!(!Identity {
            revision: 1,
            ..want
        }
        .matches(&found));
        assert!(!want.matches(&Identity {
            product_id: 0x0C1E3052,
            ..found
        }));
    }
}
