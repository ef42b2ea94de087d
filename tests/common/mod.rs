//! What the root's real-data tests share: where the BROAD recordings are.

use std::path::{Path, PathBuf};

/// The folder of the BROAD recordings, `$TRIAID_SHARED/data/broad` or else
/// `../shared/data/broad` beside the repository, when it exists.
pub fn shared_broad() -> Option<PathBuf> {
    let dir = std::env::var_os("TRIAID_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared"))
        .join("data/broad");
    dir.is_dir().then_some(dir)
}

/// The 15 public BROAD recordings, for the checks `.ci/run` runs (which need them).
pub fn public_trials() -> Vec<PathBuf> {
    let dir = shared_broad().expect("../shared/data/broad must exist for this check");
    triaid_eval::evaluate::find_recordings(&[dir]).expect("recordings")
}
