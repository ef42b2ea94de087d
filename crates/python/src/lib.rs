//! Python bindings of triaid, the extension module `triaid._triaid` behind the package
//! `triaid` (see `python/triaid/__init__.pyi` for the documented API).
//!
//! A thin layer: every number comes from the Rust crates (triaid-filter's `AnyFilter`,
//! triaid-measurement's TRIAD and TRIAID, triaid-sensors' recording reader, triaid-eval's
//! configuration overlay, evaluation and JSON report). Inputs are validated before anything
//! is computed, so bad input is a `ValueError` naming the array, row and time, never a panic;
//! batch calls run without the GIL.

// `!(x > y)` is used on purpose: it is true for NaN, which must be rejected.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod arrays;
mod config;
mod errors;
mod filter;
mod measurement;
mod recording;

use pyo3::prelude::*;

#[pymodule]
fn _triaid(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<filter::Filter>()?;
    m.add_function(wrap_pyfunction!(filter::run, m)?)?;
    m.add_function(wrap_pyfunction!(measurement::triad, m)?)?;
    m.add_function(wrap_pyfunction!(measurement::triaid_increments, m)?)?;
    m.add_function(wrap_pyfunction!(recording::read_recording, m)?)?;
    m.add_function(wrap_pyfunction!(recording::evaluate_json, m)?)?;
    filter::add_names(m)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
