//! The errors of this crate: each names the experiment, topic or file it concerns.

use std::path::PathBuf;

/// An experiment the rig cannot run (`check_experiment`): the experiment id and the limit.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExperimentRefused {
    #[error("{id}: duration {duration_s} s must be positive")]
    Duration { id: String, duration_s: f64 },
    #[error(
        "{id}: torque and position controller periods differ ({torque_s} s vs {position_s} s)"
    )]
    Periods {
        id: String,
        torque_s: f64,
        position_s: f64,
    },
    #[error("{id}: chirp must rise from a positive frequency; got {start_hz} → {end_hz} Hz")]
    ChirpFrequencies {
        id: String,
        start_hz: f64,
        end_hz: f64,
    },
    #[error("{id}: chirp up to {end_hz} Hz is at or above the controller's Nyquist rate 1/(2T) = {nyquist_hz} Hz (T = {period_s} s)")]
    Nyquist {
        id: String,
        end_hz: f64,
        nyquist_hz: f64,
        period_s: f64,
    },
    #[error("{id}: chirp amplitude {amplitude_nm} N·m is beyond the actuator's torque V_r·(P_S − P_T) = {max_torque_nm:.1} N·m")]
    Torque {
        id: String,
        amplitude_nm: f64,
        max_torque_nm: f64,
    },
    #[error("{id}: step of {amplitude_rad} rad is zero or beyond the actuator's stroke ±S = ±{stroke_rad} rad")]
    Stroke {
        id: String,
        amplitude_rad: f64,
        stroke_rad: f64,
    },
    #[error("{id}: step instant {start_s} s is outside the run (0 … {duration_s} s)")]
    StepInstant {
        id: String,
        start_s: f64,
        duration_s: f64,
    },
}

/// Writing a run's recording: the topic or file it failed on.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// A recorded message that does not encode as CDR.
    #[error("{topic}: {source}")]
    Encode {
        topic: String,
        #[source]
        source: limbact_msgs::cdr::CdrError,
    },
    /// A run that lost samples (`RunRecording::check_complete`): the topics and their counts.
    #[error("{id}: samples lost: {}", problems.join("; "))]
    SamplesLost { id: String, problems: Vec<String> },
    #[error("cannot create {}: {source}", path.display())]
    Create {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot write {}: {source}", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("writing {}: {source}", path.display())]
    Mcap {
        path: PathBuf,
        #[source]
        source: mcap::McapError,
    },
    #[error("no ros2msg definition for {0}")]
    NoSchema(String),
    #[error("cannot write the bag metadata of {name}: {source}")]
    Metadata {
        name: String,
        #[source]
        source: serde_norway::Error,
    },
    #[error("experiments: {0}")]
    Summary(#[source] serde_json::Error),
}
