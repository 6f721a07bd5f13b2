//! The one error of a refused parameter value, shared by every parameter group of the crate
//! ([`crate::params`], [`crate::arm`]).

/// A refused parameter value: which field (dotted ROS name) and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {reason}")]
pub struct ParamError {
    pub field: String,
    pub reason: String,
}
