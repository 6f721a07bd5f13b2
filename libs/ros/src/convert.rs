//! Conversions between typed parameter values and `rcl_interfaces/msg/ParameterValue`.

use crate::spec::ParamValue;
use limbact_msgs::rcl_interfaces::{parameter_type as t, ParameterValue as Msg};

pub fn to_msg(v: &ParamValue) -> Msg {
    let mut m = Msg::default();
    match v {
        ParamValue::Bool(b) => (m.type_, m.bool_value) = (t::BOOL, *b),
        ParamValue::Integer(i) => (m.type_, m.integer_value) = (t::INTEGER, *i),
        ParamValue::Double(x) => (m.type_, m.double_value) = (t::DOUBLE, *x),
        ParamValue::String(s) => (m.type_, m.string_value) = (t::STRING, s.clone()),
        ParamValue::ByteArray(a) => (m.type_, m.byte_array_value) = (t::BYTE_ARRAY, a.clone()),
        ParamValue::BoolArray(a) => (m.type_, m.bool_array_value) = (t::BOOL_ARRAY, a.clone()),
        ParamValue::IntegerArray(a) => {
            (m.type_, m.integer_array_value) = (t::INTEGER_ARRAY, a.clone())
        }
        ParamValue::DoubleArray(a) => {
            (m.type_, m.double_array_value) = (t::DOUBLE_ARRAY, a.clone())
        }
        ParamValue::StringArray(a) => {
            (m.type_, m.string_array_value) = (t::STRING_ARRAY, a.clone())
        }
    }
    m
}

/// A `rcl_interfaces/msg/ParameterValue` that is no value.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ValueTypeError {
    #[error("cannot be undeclared (value type NOT_SET)")]
    NotSet,
    #[error("has an unknown value type code {0}")]
    Unknown(u8),
}

/// `Err` for `NOT_SET` (a request to undeclare) and unknown type codes, with the reason.
pub fn from_msg(m: &Msg) -> Result<ParamValue, ValueTypeError> {
    Ok(match m.type_ {
        t::BOOL => ParamValue::Bool(m.bool_value),
        t::INTEGER => ParamValue::Integer(m.integer_value),
        t::DOUBLE => ParamValue::Double(m.double_value),
        t::STRING => ParamValue::String(m.string_value.clone()),
        t::BYTE_ARRAY => ParamValue::ByteArray(m.byte_array_value.clone()),
        t::BOOL_ARRAY => ParamValue::BoolArray(m.bool_array_value.clone()),
        t::INTEGER_ARRAY => ParamValue::IntegerArray(m.integer_array_value.clone()),
        t::DOUBLE_ARRAY => ParamValue::DoubleArray(m.double_array_value.clone()),
        t::STRING_ARRAY => ParamValue::StringArray(m.string_array_value.clone()),
        t::NOT_SET => return Err(ValueTypeError::NotSet),
        other => return Err(ValueTypeError::Unknown(other)),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip() {
        for v in [
            ParamValue::Bool(true),
            ParamValue::Integer(-4),
            ParamValue::Double(0.5),
            ParamValue::String("pi".into()),
            ParamValue::ByteArray(vec![1, 2]),
            ParamValue::BoolArray(vec![false]),
            ParamValue::IntegerArray(vec![3]),
            ParamValue::DoubleArray(vec![1.5]),
            ParamValue::StringArray(vec!["a".into()]),
        ] {
            assert_eq!(from_msg(&to_msg(&v)).unwrap(), v);
        }
        assert!(from_msg(&Msg::default())
            .unwrap_err()
            .to_string()
            .contains("NOT_SET"));
    }
}
