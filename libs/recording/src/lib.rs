//! What the scenario node writes for each run and for the whole matrix, without DDS:
//! - [`schemas`]: `ros2msg` schema texts (exact ROS type names, full dependency text);
//! - [`bag`]: a rosbag2 bag folder (`metadata.yaml` + one `.mcap` file written by the `mcap`
//!   crate: zstd chunks, CRCs, indexes, profile `ros2`) from recorded topics;
//! - [`run`]: one recorded run (every topic, per controller period) and its CSV;
//! - [`summary`]: `summary.json` (git, params, experiments, paper, aggregates);
//! - [`error`]: what each of them refuses, naming the experiment, topic or file.

pub use error::{ExperimentRefused, RecordingError};

pub mod bag;
pub mod checks;
pub mod error;
pub mod run;
pub mod schemas;
pub mod summary;
