//! The `back-and-forth` scenario is what its name says: `random`'s rotation, and along each
//! nav axis a sinusoidal acceleration of `BACK_AND_FORTH_ACCEL` at `BACK_AND_FORTH_PERIODS`.

use triaid_eval::scenario::{scenario, BACK_AND_FORTH_ACCEL, BACK_AND_FORTH_PERIODS};

#[test]
fn the_back_and_forth_scenario_swings_the_random_rotation() {
    let seed = 3;
    let swung = scenario("back-and-forth", None, seed).unwrap();
    let random = scenario("random", None, seed).unwrap();
    let duration = swung.trajectory.duration();
    assert_eq!(duration, 120.0);
    let dt = 0.01;
    let n = (duration / dt) as usize;
    let (mut peak, mut square) = ([0.0f64; 3], [0.0f64; 3]);
    for k in 0..n {
        let t = k as f64 * dt;
        let (s, r) = (swung.trajectory.state(t), random.trajectory.state(t));
        assert_eq!(s.nav_from_body, r.nav_from_body, "t = {t}");
        for i in 0..3 {
            peak[i] = peak[i].max(s.linear_accel[i].abs());
            square[i] += s.linear_accel[i].powi(2) / n as f64;
        }
    }
    for i in 0..3 {
        // Sampled every 10 ms, a sinusoid's peak is missed by at most 1 - cos(pi dt / P)
        // of it, and 120 s hold 22-32 whole periods: the mean square is half the amplitude's
        // to within half a period's share, 1 / (2 x 22).
        let (a, p) = (BACK_AND_FORTH_ACCEL, BACK_AND_FORTH_PERIODS[i]);
        let missed = 1.0 - (std::f64::consts::PI * dt / p).cos();
        assert!(
            peak[i] <= a && peak[i] >= a * (1.0 - missed),
            "axis {i}: peak {}",
            peak[i]
        );
        let half = a * a / 2.0;
        assert!(
            (square[i] - half).abs() <= half * p / (2.0 * duration),
            "axis {i}: mean square {} against {half}",
            square[i]
        );
    }
}
