//! Nonlinear model of the Limbact hydraulic elbow (`shared/design/plant-model.md`): proportional
//! valve with spool loop, two lumped hoses, vane actuator chambers, SEHA (two bodies + torsion spring)
//! or rigid mechanics, Stribeck friction with stiction, end stops and sensors. No DDS here.
//!
//! ```
//! use limbact_hydraulics::{Plant, PlantParams};
//! let mut plant = Plant::new(PlantParams::default()).unwrap();
//! plant.advance(1.0, 1.0e-3).unwrap(); // 1 V for one controller period
//! let y = plant.measure();
//! assert!(y.chamber_pressure_a_pa > 0.0);
//! ```

pub mod arm;
pub mod friction;
pub mod outputs;
pub mod param_error;
pub mod params;
pub mod plant;
pub mod sensors;
pub mod valve;

pub use arm::{ArmOutputs, ArmParams};
pub use outputs::PlantOutputs;
pub use params::{LoadCondition, Mechanics, ParamError, PlantParams};
pub use plant::{Plant, PlantError};
pub use sensors::Measurement;
