//! Each `limbact_interfaces/msg/*.msg` file against its Rust struct: same field names, same order,
//! same types. The Rust side is read through serde (what is actually serialized), not a hand list.

use limbact_msgs::limbact_interfaces::*;
use limbact_msgs::RosMessage;
use serde::ser::{self, Serialize};
use std::path::Path;

/// A serializer that records, for a struct, each field's name and ROS-like type.
struct Recorder;

#[derive(Debug)]
struct Unsupported(String);
impl std::fmt::Display for Unsupported {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for Unsupported {}
impl ser::Error for Unsupported {
    fn custom<T: std::fmt::Display>(msg: T) -> Self {
        Unsupported(msg.to_string())
    }
}

/// The recorded kind of a value: `float64`, `bool`, `string`, `struct Header`, …
type Kind = String;

struct Fields(Vec<(String, Kind)>, &'static str);

macro_rules! prim {
    ($($f:ident: $t:ty => $k:literal),*) => {
        $(fn $f(self, _v: $t) -> Result<Kind, Unsupported> { Ok($k.into()) })*
    };
}
macro_rules! unsupported {
    ($($f:ident($($a:ty),*)),*) => {
        $(fn $f(self, $(_: $a),*) -> Result<Kind, Unsupported> { Err(Unsupported(stringify!($f).into())) })*
    };
}

impl ser::Serializer for Recorder {
    type Ok = Kind;
    type Error = Unsupported;
    type SerializeSeq = ser::Impossible<Kind, Unsupported>;
    type SerializeTuple = ser::Impossible<Kind, Unsupported>;
    type SerializeTupleStruct = ser::Impossible<Kind, Unsupported>;
    type SerializeTupleVariant = ser::Impossible<Kind, Unsupported>;
    type SerializeMap = ser::Impossible<Kind, Unsupported>;
    type SerializeStruct = Fields;
    type SerializeStructVariant = ser::Impossible<Kind, Unsupported>;
    prim!(serialize_bool: bool => "bool", serialize_i8: i8 => "int8", serialize_i16: i16 => "int16",
          serialize_i32: i32 => "int32", serialize_i64: i64 => "int64", serialize_u8: u8 => "uint8",
          serialize_u16: u16 => "uint16", serialize_u32: u32 => "uint32", serialize_u64: u64 => "uint64",
          serialize_f32: f32 => "float32", serialize_f64: f64 => "float64", serialize_str: &str => "string");
    unsupported!(
        serialize_char(char),
        serialize_bytes(&[u8]),
        serialize_none(),
        serialize_unit(),
        serialize_unit_struct(&'static str),
        serialize_unit_variant(&'static str, u32, &'static str)
    );
    fn serialize_some<T: ?Sized + Serialize>(self, _: &T) -> Result<Kind, Unsupported> {
        Err(Unsupported("option".into()))
    }
    fn serialize_newtype_struct<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: &T,
    ) -> Result<Kind, Unsupported> {
        Err(Unsupported("newtype".into()))
    }
    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> Result<Kind, Unsupported> {
        Err(Unsupported("variant".into()))
    }
    fn serialize_seq(self, _: Option<usize>) -> Result<Self::SerializeSeq, Unsupported> {
        Err(Unsupported(
            "sequence (not used by limbact_interfaces)".into(),
        ))
    }
    fn serialize_tuple(self, _: usize) -> Result<Self::SerializeTuple, Unsupported> {
        Err(Unsupported("tuple".into()))
    }
    fn serialize_tuple_struct(
        self,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleStruct, Unsupported> {
        Err(Unsupported("tuple struct".into()))
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleVariant, Unsupported> {
        Err(Unsupported("tuple variant".into()))
    }
    fn serialize_map(self, _: Option<usize>) -> Result<Self::SerializeMap, Unsupported> {
        Err(Unsupported("map".into()))
    }
    fn serialize_struct(self, name: &'static str, _: usize) -> Result<Fields, Unsupported> {
        Ok(Fields(Vec::new(), name))
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeStructVariant, Unsupported> {
        Err(Unsupported("struct variant".into()))
    }
}

thread_local! {
    static LAST_FIELDS: std::cell::RefCell<Vec<(String, Kind)>> = const { std::cell::RefCell::new(Vec::new()) };
}

impl ser::SerializeStruct for Fields {
    type Ok = Kind;
    type Error = Unsupported;
    fn serialize_field<T: ?Sized + Serialize>(
        &mut self,
        key: &'static str,
        value: &T,
    ) -> Result<(), Unsupported> {
        let kind = value.serialize(Recorder)?;
        self.0.push((key.to_string(), kind));
        Ok(())
    }
    fn end(self) -> Result<Kind, Unsupported> {
        LAST_FIELDS.with(|l| *l.borrow_mut() = self.0);
        Ok(format!("struct {}", self.1))
    }
}

/// Fields of a Rust message as (name, type).
fn rust_fields<T: Serialize + Default>() -> Vec<(String, String)> {
    T::default().serialize(Recorder).expect("recordable");
    LAST_FIELDS.with(|l| l.borrow().clone())
}

/// Fields of a `.msg` file as (name, type), with nested message types mapped to `struct Name`.
fn msg_fields(path: &Path) -> Vec<(String, String)> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let mut words = line.split_whitespace();
        let (Some(ty), Some(name), None) = (words.next(), words.next(), words.next()) else {
            panic!(
                "{}:{}: expected 'type name', got '{line}'",
                path.display(),
                n + 1
            );
        };
        assert!(
            !name.contains('='),
            "{}:{}: constants are not used",
            path.display(),
            n + 1
        );
        let ty = match ty.rsplit_once('/') {
            Some((_pkg, t)) => format!("struct {t}"),
            None => ty.to_string(),
        };
        out.push((name.to_string(), ty));
    }
    out
}

fn check<T: RosMessage + Default>() {
    let (_pkg, _, name) = T::ros_type_parts();
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("limbact_interfaces/msg")
        .join(format!("{name}.msg"));
    assert_eq!(
        rust_fields::<T>(),
        msg_fields(&path),
        "{name}: Rust struct and {} differ",
        path.display()
    );
}

#[test]
fn rust_types_match_the_msg_files() {
    check::<ValveCommand>();
    check::<TorqueReference>();
    check::<PositionReference>();
    check::<HydraulicState>();
    check::<TorqueControllerState>();
    check::<PositionControllerState>();
    check::<InteractionTorque>();
    check::<ArmState>();
    check::<DiagnosticCommand>();
    check::<DiagnosticControllerState>();
}

#[test]
fn every_msg_file_has_a_rust_type_and_is_in_cmakelists() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("limbact_interfaces");
    let cmake = std::fs::read_to_string(dir.join("CMakeLists.txt")).expect("CMakeLists.txt");
    let known = [
        "ValveCommand",
        "TorqueReference",
        "PositionReference",
        "HydraulicState",
        "TorqueControllerState",
        "PositionControllerState",
        "InteractionTorque",
        "ArmState",
        "DiagnosticCommand",
        "DiagnosticControllerState",
    ];
    let mut found = Vec::new();
    for entry in std::fs::read_dir(dir.join("msg")).expect("msg dir") {
        let file = entry
            .expect("dir entry")
            .file_name()
            .into_string()
            .expect("utf-8 name");
        let stem = file
            .strip_suffix(".msg")
            .unwrap_or_else(|| panic!("unexpected file {file}"));
        assert!(
            known.contains(&stem),
            "{file} has no Rust type in limbact_msgs::limbact_interfaces"
        );
        assert!(
            cmake.contains(&format!("\"msg/{file}\"")),
            "{file} missing from CMakeLists.txt"
        );
        found.push(stem.to_string());
    }
    assert_eq!(found.len(), known.len());
}

#[test]
fn the_recorder_sees_nested_types() {
    let f = rust_fields::<limbact_msgs::std_msgs::Header>();
    assert_eq!(
        f,
        vec![
            ("stamp".to_string(), "struct Time".to_string()),
            ("frame_id".to_string(), "string".to_string())
        ]
    );
}
