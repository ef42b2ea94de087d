//! One row of a recording as the reader yields it and the writer takes it ([`Record`]), and
//! its conversion between float types.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use triaid_measurement::{ImuSample, Real};

/// One row of a recording: the sample, its optional truth and movement flag, and where it was.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Record<T: Real> {
    /// The IMU sample (body frame, SI units; `mag` is `Some` only for fresh values).
    pub sample: ImuSample<T>,
    /// Truth orientation `nav_from_body` (nav = ENU), `None` if the file has no truth columns
    /// or this row's truth is `nan`.
    pub truth: Option<UnitQuaternion<T>>,
    /// The `moving` flag, `None` if the file has no such column.
    pub moving: Option<bool>,
    /// 1-based line number in the file (the header is line 1); 0 for records not read from a
    /// file (e.g. simulated).
    pub line: u64,
}

/// Converts a record between float types.
pub fn convert_record<T: Real>(r: &Record<f64>) -> Record<T> {
    let c = |v: &Vector3<f64>| v.map(T::lit);
    Record {
        sample: ImuSample {
            t: r.sample.t,
            gyro: r.sample.gyro.as_ref().map(c),
            accel: c(&r.sample.accel),
            mag: r.sample.mag.as_ref().map(c),
        },
        truth: r.truth.map(|q| {
            let q = q.into_inner();
            UnitQuaternion::new_unchecked(Quaternion::new(
                T::lit(q.w),
                T::lit(q.i),
                T::lit(q.j),
                T::lit(q.k),
            ))
        }),
        moving: r.moving,
        line: r.line,
    }
}
