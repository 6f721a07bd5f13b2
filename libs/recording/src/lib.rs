//! What the scenario node writes for each run and for the whole matrix, without DDS:
//! - [`mcap`]: a minimal, indexed MCAP writer (uncompressed chunks, message and chunk indexes,
//!   statistics) with the `ros2` profile, as `ros2 bag`, Foxglove and PlotJuggler read it;
//! - [`schemas`]: `ros2msg` schema texts (exact ROS type names, full dependency text);
//! - [`bag`]: a rosbag2 bag folder (`metadata.yaml` + one `.mcap` file) from recorded topics;
//! - [`run`]: one recorded run (every topic, per controller period) and its CSV;
//! - [`summary`]: `summary.json` (git, params, experiments, paper, aggregates).

pub mod bag;
pub mod checks;
pub mod mcap;
pub mod run;
pub mod schemas;
pub mod summary;
