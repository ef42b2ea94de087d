//! The per-sample paths allocate nothing: a counting global allocator watches this thread
//! while samples are pushed through the measurement sources.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use nalgebra::{UnitQuaternion, Vector3};
use triaid::filter::{AttitudeFilter, Variant};
use triaid::measurement::{
    so3, AttitudeObserver, GyroConfig, GyroIncrements, ImuCalibration, ImuSample, IncrementSource,
    MagCalibration, References, TiltCompass, Triad, TriadConfig, Triaid, TriaidConfig,
};

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations_during(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.with(|c| c.get());
    f();
    ALLOCATIONS.with(|c| c.get()) - before
}

fn samples() -> Vec<ImuSample<f64>> {
    let refs = References::<f64>::from_inclination_declination(1.08, 0.0);
    let mut q = UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3);
    (0..1000)
        .map(|k| {
            let d = Vector3::new(0.01, 0.02, -0.01);
            q *= so3::exp(&d);
            let mag = (k % 3 != 1).then(|| q.inverse() * refs.field.into_inner() * 50.0);
            ImuSample::new(
                k as f64 * 0.01,
                d / 0.01,
                q.inverse() * refs.up.into_inner() * 9.81,
                mag,
            )
        })
        .collect()
}

#[test]
fn measurement_sources_do_not_allocate_per_sample() {
    let data = samples();
    let mut triaid = Triaid::new(TriaidConfig::default()).unwrap();
    let mut gyro = GyroIncrements::new(GyroConfig::default()).unwrap();
    let refs = References::from_inclination_declination(1.08, 0.0);
    let triad = Triad::new(TriadConfig::default(), refs).unwrap();
    let compass = TiltCompass::new(TriadConfig::default(), 0.0).unwrap();
    let mut produced = 0;
    let n = allocations_during(|| {
        // A calibration, built and validated (an SVD) while watched, applied to every sample.
        let soft = nalgebra::Matrix3::new(1.0, 0.01, 0.0, 0.01, 1.0, 0.0, 0.0, 0.0, 1.0);
        let mag = MagCalibration::new(Vector3::zeros(), soft).unwrap();
        let cal = ImuCalibration {
            mag: Some(mag),
            gyro_bias: Some(Vector3::zeros()),
        };
        for s in &data {
            let s = &cal.apply(s);
            produced += triaid.push(s).unwrap().is_some() as usize;
            produced += gyro.push(s).unwrap().is_some() as usize;
            if s.mag.is_some() {
                produced += triad.observe(s).is_ok() as usize + compass.observe(s).is_ok() as usize;
            }
        }
    });
    assert!(produced > 2000, "the loop really ran ({produced} outputs)");
    assert_eq!(n, 0, "{n} allocations in the per-sample path");
}

#[test]
fn every_filter_variant_updates_without_allocating() {
    let data = samples();
    for variant in Variant::ALL {
        let mut filter = variant.build::<f64>().unwrap();
        let mut accepted = 0;
        let n = allocations_during(|| {
            for s in &data {
                accepted += filter.update(s).is_ok() as usize;
            }
        });
        assert!(
            accepted > 900,
            "{variant}: only {accepted} samples accepted"
        );
        assert_eq!(n, 0, "{variant}: {n} allocations in the per-sample path");
    }
}

/// Samples without a gyro value (one in seven) cost no allocation either, whether the filter
/// bridges them or refuses them.
#[test]
fn a_missing_gyro_costs_no_allocation() {
    let data: Vec<ImuSample<f64>> = samples()
        .into_iter()
        .enumerate()
        .map(|(k, s)| ImuSample {
            gyro: s.gyro.filter(|_| k % 7 != 3),
            ..s
        })
        .collect();
    for variant in Variant::ALL {
        let mut filter = variant.build::<f64>().unwrap();
        let mut refused = 0;
        let n = allocations_during(|| {
            for s in &data {
                refused += usize::from(filter.update(s).is_err());
            }
        });
        assert!(refused < data.len(), "{variant}: every sample refused");
        assert_eq!(n, 0, "{variant}: {n} allocations in the per-sample path");
    }
}

/// The online hard-iron estimate (learning, being applied, correcting) costs no allocation.
#[test]
fn the_online_hard_iron_estimate_does_not_allocate() {
    use triaid::filter::eskf::{Eskf, HardIronConfig};
    // A rotation about an axis that wanders (about one fixed axis, as in `samples`, the
    // offset along it is unobservable and the estimate rightly never applied).
    let offset = Vector3::new(10.0, -5.0, 8.0);
    let refs = References::<f64>::from_inclination_declination(1.08, 0.0);
    let mut q = UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3);
    let data: Vec<_> = (0..1000)
        .map(|k| {
            let a = k as f64 * 0.01;
            let d = Vector3::new((1.3 * a).sin(), (0.7 * a).cos(), (0.9 * a).sin()) * 0.02;
            q *= so3::exp(&d);
            let mag = (k % 3 != 1).then(|| q.inverse() * refs.field.into_inner() * 50.0 + offset);
            ImuSample::new(a, d / 0.01, q.inverse() * refs.up.into_inner() * 9.81, mag)
        })
        .collect();
    let mut config = Variant::Eskf.eskf_config::<f64>().unwrap();
    config.hard_iron = Some(HardIronConfig::default());
    let mut filter = Eskf::new(config).unwrap();
    let mut accepted = 0;
    let n = allocations_during(|| {
        for s in &data {
            accepted += filter.update(s).is_ok() as usize;
        }
    });
    let est = filter.hard_iron().unwrap();
    assert!(est.applied, "the applied path ran: {est:?}");
    assert!((est.offset - offset).norm() < 0.1, "{est:?}");
    assert!(accepted > 900, "only {accepted} samples accepted");
    assert_eq!(n, 0, "{n} allocations in the per-sample path");
}

/// The gyro scale-factor states (learning while the body turns, in every gyro-propagated
/// variant, 9-axis and 6-axis) cost no allocation.
#[test]
fn the_gyro_scale_states_do_not_allocate() {
    use triaid::filter::eskf::{Eskf, GyroScaleConfig};
    let data = samples();
    for variant in [
        Variant::Eskf,
        Variant::EskfGyroVector,
        Variant::EskfGyroTriaid,
        Variant::Eskf6d,
    ] {
        let mut config = variant.eskf_config::<f64>().unwrap();
        config.gyro_scale = Some(GyroScaleConfig::default());
        let mut filter = Eskf::new(config).unwrap();
        let mut accepted = 0;
        let n = allocations_during(|| {
            for s in &data {
                accepted += filter.update(s).is_ok() as usize;
            }
        });
        assert!(filter.gyro_scale().is_some(), "{variant}: the block is on");
        assert!(
            accepted > 900,
            "{variant}: only {accepted} samples accepted"
        );
        assert_eq!(n, 0, "{variant}: {n} allocations in the per-sample path");
    }
}
