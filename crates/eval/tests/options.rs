//! An evaluation's replay options are checked before any recording is read, for every caller
//! (the `triaid eval` command, the Python bindings, the library).

use std::path::PathBuf;

use triaid_eval::evaluate::{evaluate_request, EvalOptions, EvalRequest};
use triaid_eval::EvalError;

fn evaluate(options: EvalOptions) -> Result<(), EvalError> {
    // A file that does not exist: reading it would be an I/O error.
    let files = [PathBuf::from("no/such/recording.csv")];
    let request = EvalRequest {
        options,
        ..EvalRequest::default()
    };
    evaluate_request(&files, &["gyro".to_string()], &request, || ()).map(|_| ())
}

#[test]
fn replay_options_that_describe_no_replay_are_refused_naming_them() {
    let cases = [
        (Some(0), None, "decimate"),
        (None, Some(f64::NAN), "start_before_motion"),
        (None, Some(-0.5), "start_before_motion"),
        (None, Some(f64::INFINITY), "start_before_motion"),
    ];
    for (decimate, start_before_motion, name) in cases {
        let err = evaluate(EvalOptions {
            decimate,
            start_before_motion,
            ..EvalOptions::default()
        })
        .unwrap_err();
        assert!(
            matches!(&err, EvalError::Invalid(m) if m.starts_with(name)),
            "{decimate:?} {start_before_motion:?}: {err}"
        );
    }
    // Valid ones pass the check and go on to read the file.
    let err = evaluate(EvalOptions {
        decimate: Some(1),
        start_before_motion: Some(0.0),
        ..EvalOptions::default()
    })
    .unwrap_err();
    assert!(
        !matches!(err, EvalError::Invalid(_)) && err.to_string().contains("no/such/recording.csv"),
        "{err}"
    );
}
