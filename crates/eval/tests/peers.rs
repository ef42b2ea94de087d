//! The peer filters' frames (with the `peers` feature): on a BROAD trial, VQF lands near its
//! published accuracy (a frame mistake would give tens of degrees). Needs `../shared`, so it
//! is `#[ignore]`d; `.ci/run` runs it with `--ignored`, and it fails when the file is missing.
#![cfg(feature = "peers")]

use std::path::Path;

use triaid_eval::evaluate::{evaluate_records, load_recording};
use triaid_eval::filters::build_filter;

#[test]
#[ignore = "needs ../shared"]
fn peers_score_sensibly_on_broad() {
    let file = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/broad/01_undisturbed_slow_rotation_A.csv.gz");
    assert!(
        file.is_file(),
        "BROAD data not found: {} is missing (this ignored test needs ../shared)",
        file.display()
    );
    let records = load_recording(&file).unwrap();
    for (name, bound) in [
        ("peer-vqf", 3.0),
        ("peer-madgwick", 5.0),
        ("peer-mahony", 15.0),
    ] {
        let mut f = build_filter(name).unwrap();
        let r = evaluate_records("01", name, f.as_mut(), &records);
        assert!(r.scores.total_rmse_deg < bound, "{name}: {:?}", r.scores);
        assert!(
            r.scores.inclination_rmse_deg < 2.0,
            "{name}: {:?}",
            r.scores
        );
    }
}
