//! Built-in simulation scenarios of the AH100B model, by name.

use nalgebra::Vector3;
use triaid_sensors::simulation::{level, Simulation};
use triaid_sensors::trajectory::{
    ConstantRate, Flight, Ramp, SmoothProfile, SmoothRandom, SmoothRandomConfig, Static, Trajectory,
};
use triaid_sensors::{Ah100b, Disturbance, Environment, GyroFullScale};

use crate::EvalError;

/// Names of the scenarios, in the order of the CLI help.
pub const SCENARIO_NAMES: &[&str] = &[
    "static",
    "constant-rate",
    "paper-ramp",
    "random",
    "flight",
    "flight-roll",
    "magnetic-disturbance",
    "back-and-forth",
];

/// The `back-and-forth` scenario's acceleration along each nav axis, m/s² (amplitude): with
/// [`BACK_AND_FORTH_PERIODS`] a displacement of about 1 m, a person swinging the sensor in
/// wide arcs, a ship's sway.
pub const BACK_AND_FORTH_ACCEL: f64 = 2.0;
/// The `back-and-forth` scenario's periods along east, north and up, s: slower than a 3 s
/// accelerometer low-pass averages (it keeps 20-27 % of each).
pub const BACK_AND_FORTH_PERIODS: [f64; 3] = [3.7, 5.3, 4.4];

/// A boxed trajectory.
pub type DynTrajectory = Box<dyn Trajectory + Send>;

/// A scenario: a trajectory, an environment and the module model.
pub struct Scenario {
    /// The motion.
    pub trajectory: DynTrajectory,
    /// Gravity, field and disturbances.
    pub environment: Environment,
    /// The sensor module.
    pub model: Ah100b,
}

/// The demo's flight: [`Flight::default`] cut to its first 120 s (stand, take-off roll,
/// climb, level-off, a right turn).
pub fn demo_flight() -> Flight {
    Flight {
        duration: 120.0,
        ..Flight::default()
    }
}

/// The demo's flight with an aileron roll in its last level stretch: a full turn about the
/// forward axis from 110 to 111.5 s (smoothstep, peak 360 deg/s: beyond the gyro's 250 dps
/// setting, inside 500), the fast manoeuvre that saturates a gyro set to a small range.
pub fn roll_flight() -> Flight {
    Flight {
        roll: SmoothProfile {
            knots: vec![(110.0, 0.0), (111.5, 2.0 * std::f64::consts::PI)],
        },
        ..demo_flight()
    }
}

/// Builds scenario `name` (see [`SCENARIO_NAMES`]) with an optional duration (s; default
/// the scenario's own) and a seed for the random motion.
///
/// - `static`: level, heading 30° from east, 60 s.
/// - `constant-rate`: a constant 20°/s about a tilted body axis, 60 s.
/// - `paper-ramp`: the paper's Fig. 3 ramp (increment grows by 0.01° per sample to 5°).
/// - `random`: smooth random rotation and acceleration (1 Hz band), 120 s.
/// - `flight`: the demo's flight, 120 s.
/// - `flight-roll`: the demo's flight with an aileron roll at 110 s ([`roll_flight`]).
/// - `magnetic-disturbance`: the flight with a 25 µT field offset from 40 to 60 s and a
///   magnet passing 10 cm away at 90 s.
/// - `back-and-forth`: `random`'s rotation with its translation replaced by a sinusoidal
///   acceleration of [`BACK_AND_FORTH_ACCEL`] along each nav axis at
///   [`BACK_AND_FORTH_PERIODS`], 120 s.
pub fn scenario(name: &str, duration: Option<f64>, seed: u64) -> Result<Scenario, EvalError> {
    if let Some(d) = duration {
        if !(d.is_finite() && d > 0.0) {
            return Err(EvalError::Invalid(format!(
                "--duration: must be a positive number of seconds, got {d}"
            )));
        }
    }
    let env = Environment::changchun();
    let model = Ah100b::default();
    if let Some(d) = duration {
        // The simulation counts `duration × rate` samples; beyond 2^53 that count is no
        // longer exact in an f64 (and far beyond it overflows).
        if d * model.output_rate_hz > 2f64.powi(53) {
            return Err(EvalError::Invalid(format!(
                "--duration: {d:e} s is too long (at most 2^53 samples, {:.1e} s at {} Hz)",
                2f64.powi(53) / model.output_rate_hz,
                model.output_rate_hz
            )));
        }
    }
    let d = |default: f64| duration.unwrap_or(default);
    let trajectory: DynTrajectory = match name {
        "static" => Box::new(Static {
            nav_from_body: level(30f64.to_radians()),
            duration: d(60.0),
        }),
        "constant-rate" => Box::new(ConstantRate {
            initial: level(0.0),
            rate: Vector3::new(0.1, -0.2, 0.3).normalize() * 20f64.to_radians(),
            duration: d(60.0),
        }),
        "paper-ramp" => {
            let mut r = Ramp::paper(model.output_rate_hz);
            if let Some(d) = duration {
                r.duration = d;
            }
            Box::new(r)
        }
        "random" => Box::new(SmoothRandom::new(&SmoothRandomConfig {
            duration: d(120.0),
            seed,
            ..SmoothRandomConfig::default()
        })),
        "back-and-forth" => Box::new(
            SmoothRandom::new(&SmoothRandomConfig {
                duration: d(120.0),
                seed,
                ..SmoothRandomConfig::default()
            })
            .with_sinusoidal_acceleration(
                BACK_AND_FORTH_ACCEL,
                BACK_AND_FORTH_PERIODS,
                seed,
            ),
        ),
        "flight" | "magnetic-disturbance" => Box::new(Flight {
            duration: d(120.0),
            ..Flight::default()
        }),
        "flight-roll" => Box::new(Flight {
            duration: d(120.0),
            ..roll_flight()
        }),
        _ => {
            return Err(EvalError::Invalid(format!(
                "unknown scenario `{name}` (known: {})",
                SCENARIO_NAMES.join(", ")
            )))
        }
    };
    let environment = if name == "magnetic-disturbance" {
        env.with(Disturbance::FieldRegion {
            offset: Vector3::new(25.0, 0.0, 0.0),
            start: 40.0,
            end: 60.0,
            ramp: 2.0,
        })
        .with(Disturbance::PassingDipole {
            moment: Vector3::new(0.0, 0.0, 1.0),
            closest: Vector3::new(0.1, 0.0, 0.0),
            velocity: Vector3::new(0.0, 0.5, 0.0),
            t_closest: 90.0,
        })
    } else {
        env
    };
    Ok(Scenario {
        trajectory,
        environment,
        model,
    })
}

impl Scenario {
    /// The scenario with the module's gyro at full-scale setting `fs`.
    pub fn with_gyro_full_scale(mut self, fs: GyroFullScale) -> Self {
        self.model = self.model.with_gyro_full_scale(fs);
        self
    }

    /// The simulation of this scenario with `seed`.
    pub fn simulation(self, seed: u64) -> Result<Simulation<DynTrajectory, f64>, EvalError> {
        Simulation::new(self.trajectory, self.environment, self.model, seed)
            .map_err(|e| EvalError::Invalid(format!("simulation: {e}")))
    }
}
