//! A recording played backwards (`triaid_eval::reversal`) is a recording of the reversed
//! motion: its gyro rates, integrated from its first truth, follow its truth, as the
//! original's do.

use nalgebra::UnitQuaternion;
use triaid_eval::reversal::reverse_in_time;
use triaid_eval::scenario::scenario;
use triaid_eval::Record;
use triaid_measurement::so3;
use triaid_sensors::params::Ah100b;

/// The largest angle (rad) between the truth and the gyro rates of `records` integrated
/// from the first truth (each row's rate over the interval that ends at it).
fn integration_error(records: &[Record<f64>]) -> f64 {
    let mut q: UnitQuaternion<f64> = records[0].truth.unwrap();
    let mut worst: f64 = 0.0;
    for pair in records.windows(2) {
        let dt = pair[1].sample.t - pair[0].sample.t;
        q *= so3::exp(&(pair[1].sample.gyro.unwrap() * dt));
        worst = worst.max(q.angle_to(&pair[1].truth.unwrap()));
    }
    worst
}

/// The ideal (error-free) AH100B on the built-in flight (120 s, 100 Hz, turns and a climb).
/// Integrating the forward rates errs by the rectangle rule's `e_fwd`. Played backwards, each
/// interval's rate comes from the row at its other end, so each step differs from the
/// forward one by at most `|w_k - w_(k-1)| dt`: the backward error is within `e_fwd` plus the
/// sum of those. Without the rates negated it is the whole flight's rotation.
#[test]
fn the_rates_of_a_reversed_flight_carry_its_truth() {
    let mut s = scenario("flight", None, 7).unwrap();
    s.model = Ah100b::ideal();
    let forward: Vec<Record<f64>> = s.simulation(7).unwrap().collect();
    let e_fwd = integration_error(&forward);
    let shift: f64 = forward
        .windows(2)
        .map(|p| {
            let dt = p[1].sample.t - p[0].sample.t;
            (p[1].sample.gyro.unwrap() - p[0].sample.gyro.unwrap()).norm() * dt
        })
        .sum();
    let mut backward = forward.clone();
    reverse_in_time(&mut backward);
    let e_bwd = integration_error(&backward);
    eprintln!(
        "forward {:.4} deg, backward {:.4} deg, bound {:.4} deg",
        e_fwd.to_degrees(),
        e_bwd.to_degrees(),
        (e_fwd + shift).to_degrees()
    );
    assert!(e_bwd <= e_fwd + shift, "{e_bwd} > {e_fwd} + {shift}");
    // The check can fail: the same rows with the rates left as they were.
    let mut unnegated = backward.clone();
    for r in &mut unnegated {
        r.sample.gyro = r.sample.gyro.map(|w| -w);
    }
    let e_wrong = integration_error(&unnegated);
    assert!(e_wrong > 10.0 * (e_fwd + shift), "{e_wrong}");
    // The accelerometer and the truth are the original rows' (the specific force at an
    // attitude does not depend on the direction of time).
    let n = forward.len();
    for (k, r) in backward.iter().enumerate() {
        let o = &forward[n - 1 - k];
        assert_eq!((r.sample.accel, r.truth), (o.sample.accel, o.truth));
    }
}
