//! # triaid-eval
//!
//! Scores attitude filters against ground truth and compares them: the BROAD metric
//! ([`metric`]), a runner that feeds records to any [`AttitudeFilter`] and measures what it
//! fused, rejected and cost ([`runner`]), evaluation of many files × filters in parallel with
//! markdown and JSON reports ([`evaluate`], [`report`]), plots ([`plot`]; one recording's
//! errors with a fault model's windows: [`trial_plot`]), recordings played backwards as more
//! test data ([`reversal`]), and whole-file outputs that are never left half-written
//! ([`output`]).
//!
//! Conventions are the workspace's: ENU navigation frame, `nav_from_body` Hamilton
//! quaternions, SI units; reports give angles in degrees.
#![forbid(unsafe_code)]
#![warn(missing_docs)]
// `!(x > y)` is used on purpose: it is true for NaN, which must be rejected.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod crossval;
pub mod decimation;
pub mod demo;
pub mod evaluate;
pub mod faults;
pub mod filters;
pub mod increments;
pub mod metric;
pub mod output;
pub mod paper;
#[cfg(feature = "peer-vqf")]
pub mod peers;
pub mod phases;
pub mod plot;
pub mod report;
pub mod reversal;
pub mod runner;
pub mod scenario;
pub mod trial_plot;

mod error;

pub use error::EvalError;
pub use metric::{
    AttitudeError, Consistency, ConsistencyAccumulator, ErrorAccumulator, MeanConsistency,
    MeanScores, Scores,
};
pub use runner::{run_filter, ErrorSeries, GyroFaultTally, Run, RunOptions, Tally};

pub use triaid_filter::AttitudeFilter;
pub use triaid_sensors::recording::Record;
