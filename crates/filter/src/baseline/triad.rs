//! TRIAD per sample ([`TriadFilter`]): no memory but the last fresh magnetometer value.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use triaid_measurement::{ImuSample, Real, Triad, TriadConfig};

use super::{fresh_status, InitConfig};
use crate::common::{check_sample, initial_triad};
use crate::{AttitudeFilter, FilterError, FusionOutcome, StepStatus};

/// Configuration of [`TriadFilter`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, default),
    serde(bound(deserialize = "T: Real + serde::Deserialize<'de>"))
)]
pub struct TriadFilterConfig<T> {
    /// TRIAD settings. Default [`TriadConfig::default`].
    pub triad: TriadConfig<T>,
    /// Magnetic declination, rad, positive east. Default 0.
    pub declination: T,
}

impl<T: Real> Default for TriadFilterConfig<T> {
    fn default() -> Self {
        Self {
            triad: TriadConfig::default(),
            declination: T::zero(),
        }
    }
}

/// TRIAD per sample, from the current accelerometer and the last fresh magnetometer value.
/// The reference field's dip is taken from the first sample (it does not matter for the
/// accelerometer anchor).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TriadFilter<T: Real> {
    config: TriadFilterConfig<T>,
    triad: Option<Triad<T>>,
    mag: Option<Vector3<T>>,
    solution: Option<(UnitQuaternion<T>, Matrix3<T>)>,
    last_t: Option<f64>,
    status: StepStatus<T>,
}

impl<T: Real> TriadFilter<T> {
    /// Creates the filter; fails on an invalid configuration.
    pub fn new(config: TriadFilterConfig<T>) -> Result<Self, FilterError> {
        InitConfig {
            triad: config.triad,
            declination: config.declination,
            use_magnetometer: true,
        }
        .validate()?;
        Ok(Self {
            config,
            triad: None,
            mag: None,
            solution: None,
            last_t: None,
            status: StepStatus::default(),
        })
    }
}

impl<T: Real> AttitudeFilter<T> for TriadFilter<T> {
    fn update(&mut self, sample: &ImuSample<T>) -> Result<&StepStatus<T>, FilterError> {
        check_sample(sample, self.last_t, None)?;
        let triad = match self.triad {
            Some(t) => t,
            None => initial_triad(sample, &self.config.triad, self.config.declination)?.triad,
        };
        let mag = sample.mag.or(self.mag).ok_or(FilterError::NotInitialised(
            "the first sample needs a fresh magnetometer value",
        ))?;
        self.status = fresh_status(sample.t);
        match triad.solve(&sample.accel, &mag, sample.t) {
            Ok(s) => {
                self.solution = Some((s.nav_from_body, s.covariance));
                self.status.attitude = Some(FusionOutcome::Fused {
                    innovation: Vector3::zeros(),
                    innovation_variance: s.covariance.diagonal(),
                    test_ratio: T::zero(),
                });
            }
            Err(_) if self.solution.is_some() => {
                self.status.attitude = Some(FusionOutcome::Rejected {
                    reason: crate::RejectReason::Degenerate,
                    test_ratio: None,
                });
            }
            Err(e) => return Err(e.into()),
        }
        self.triad = Some(triad);
        self.mag = Some(mag);
        self.last_t = Some(sample.t);
        Ok(&self.status)
    }

    fn nav_from_body(&self) -> Option<UnitQuaternion<T>> {
        self.solution.map(|s| s.0)
    }

    fn attitude_covariance(&self) -> Option<Matrix3<T>> {
        self.solution.map(|s| s.1)
    }

    fn status(&self) -> &StepStatus<T> {
        &self.status
    }

    fn uses_magnetometer(&self) -> bool {
        true
    }

    fn reset(&mut self) {
        *self = Self::new(self.config).expect("configuration was validated");
    }
}
