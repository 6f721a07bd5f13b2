//! The paper's experiments, shared by the offline runner (`limbact-sim`) and the scenario node:
//! reference signals ([`reference`]), the metrics of `shared/design/experiments.md` ([`metrics`]),
//! the experiment matrix ([`matrix`]), an in-process closed loop ([`closed_loop`]) and CSV recording
//! ([`record`]).

pub mod beyond;
pub mod bound;
pub mod closed_loop;
pub mod diagnostic;
pub mod identify;
pub mod matrix;
pub mod metrics;
pub mod record;
pub mod reference;

pub use closed_loop::{
    evaluate, judged_output, run_experiment, ClosedLoop, ExperimentResult, LoopError,
    ResultMetrics, RunRecord, Sample, Setup,
};
pub use matrix::{ControllerFamily, ExperimentSpec, LoopKind, MatrixConfig};
