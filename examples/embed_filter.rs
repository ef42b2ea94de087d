//! Embedding a filter in a sample loop: each time the sensor delivers a sample, feed it to the
//! filter, then read the attitude and what the step fused or rejected.
//!
//! The samples come from the simulated AH100B here; in a real program they come from the
//! serial port (`triaid::sensors::protocol::FrameReader`) or your own driver, converted to
//! SI units in the body frame (`ImuSample`: rad/s, m/s², magnetometer `Some` only when fresh).
//!
//! Run: `cargo run --release --example embed_filter`

use nalgebra::{UnitQuaternion, Vector3};
use triaid::filter::{AnyFilter, AttitudeFilter, FusionOutcome};
use triaid::measurement::{earth_acceleration, frames, EulerZyx, ImuSample};
use triaid::sensors::environment::normal_gravity;
use triaid::sensors::simulation::Simulation;
use triaid::sensors::trajectory::Flight;
use triaid::sensors::{Ah100b, Environment};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let flight = Flight {
        duration: 60.0,
        ..Flight::default()
    };
    let sensor = Simulation::<_, f64>::new(flight, Environment::changchun(), Ah100b::default(), 1)?;
    let mut filter = AnyFilter::<f64>::from_name("eskf")?;
    // The local gravity, for the acceleration with gravity removed: the normal gravity of
    // the site's latitude and height (Changchun, where the simulation flies).
    let g = normal_gravity(43.82, 220.0);
    let mut rejected_gravity = 0;
    for record in sensor {
        let sample: ImuSample<f64> = record.sample;
        match filter.update(&sample) {
            // A refused sample leaves the filter unchanged; a real loop would log and go on.
            Err(e) => eprintln!("t = {:.2} s: sample refused: {e}", sample.t),
            Ok(status) => {
                if let Some(FusionOutcome::Rejected { .. }) = status.gravity {
                    rejected_gravity += 1;
                }
            }
        }
        // Once a second: the attitude as aerospace roll/pitch/yaw (NED, deg). The simulated
        // body frame is forward-left-up; aerospace angles are those of forward-right-down,
        // π about x away.
        if (sample.t * 100.0).round() as i64 % 100 == 0 {
            if let Some(q) = filter.nav_from_body() {
                let frd = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
                let e = EulerZyx::from_rotation(&(frames::ned_from_body(&q) * frd));
                // The body's own acceleration, east / north / up (m/s², zero in steady
                // flight): the specific force turned by the attitude, less gravity.
                let a = earth_acceleration(&q, &sample.accel, g);
                println!(
                    "t = {:5.1} s  roll {:7.2}  pitch {:6.2}  yaw {:7.2} deg  acceleration \
                     E {:5.2} N {:5.2} U {:5.2} m/s²",
                    sample.t,
                    e.roll.to_degrees(),
                    e.pitch.to_degrees(),
                    e.yaw.to_degrees(),
                    a.x,
                    a.y,
                    a.z
                );
            }
        }
    }
    println!("gravity observations rejected (accelerating): {rejected_gravity}");
    if let Some(b) = filter.gyro_bias() {
        println!("gyro bias estimate: {:.4?} deg/s", b.map(f64::to_degrees));
    }
    Ok(())
}
