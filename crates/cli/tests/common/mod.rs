//! What the end-to-end tests of the `triaid` command share: running the binary, in a folder
//! or not, and asserting that it succeeded.
#![allow(dead_code)] // each test file uses its own part

use std::path::Path;
use std::process::{Command, Output};

/// Runs the binary with `args` in `dir` (the test's working folder when `None`).
pub fn triaid_in(dir: Option<&Path>, args: &[&str]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_triaid"));
    c.args(args);
    if let Some(d) = dir {
        c.current_dir(d);
    }
    c.output().expect("the binary runs")
}

/// Runs the binary with `args`.
pub fn triaid(args: &[&str]) -> Output {
    triaid_in(None, args)
}

/// Runs the binary with `args` and asserts that it succeeded (naming its stderr if not).
pub fn ok(args: &[&str]) -> Output {
    let o = triaid(args);
    assert!(
        o.status.success(),
        "triaid {args:?} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// A path as the `&str` an argument needs.
pub fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}
