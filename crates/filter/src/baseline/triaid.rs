//! Integrated TRIAID increments ([`TriaidFilter`], the paper's Fig. 6).

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use triaid_measurement::{so3, ImuSample, IncrementSource, Real, Triaid, TriaidConfig};

use super::fresh_status;
use crate::common::{check_max_dt, check_sample, initial_triad, Gap, Initial};
use crate::{AttitudeFilter, FilterError, FusionOutcome, StepStatus};

/// Configuration of [`TriaidFilter`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, default),
    serde(bound(deserialize = "T: Real + serde::Deserialize<'de>"))
)]
pub struct TriaidFilterConfig<T> {
    /// The TRIAID source (TRIAD settings, extraction, longest span).
    pub triaid: TriaidConfig<T>,
    /// Magnetic declination for the initial TRIAD, rad, positive east. Default 0.
    pub declination: T,
}

impl<T: Real> Default for TriaidFilterConfig<T> {
    fn default() -> Self {
        Self {
            triaid: TriaidConfig::default(),
            declination: T::zero(),
        }
    }
}

/// Integrated TRIAID increments (the paper's Fig. 6): initialised by TRIAD, then
/// `q <- q Exp(dtheta)` for every TRIAID increment. With the exact extraction the product
/// telescopes to TRIAD of the latest frame; its covariance is then that frame's covariance
/// (the correlation of consecutive increments cancels exactly; summing the increments'
/// covariances as if independent would grow without bound).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TriaidFilter<T: Real> {
    config: TriaidFilterConfig<T>,
    source: Triaid<T>,
    q: Option<UnitQuaternion<T>>,
    covariance: Matrix3<T>,
    last_t: Option<f64>,
    gap: Gap,
    status: StepStatus<T>,
}

impl<T: Real> TriaidFilter<T> {
    /// Creates the filter; fails on an invalid configuration.
    pub fn new(config: TriaidFilterConfig<T>) -> Result<Self, FilterError> {
        check_max_dt(config.triaid.max_dt)?;
        Ok(Self {
            config,
            source: Triaid::new(config.triaid)?,
            q: None,
            covariance: Matrix3::zeros(),
            last_t: None,
            gap: Gap::default(),
            status: StepStatus::default(),
        })
    }
}

impl<T: Real> AttitudeFilter<T> for TriaidFilter<T> {
    fn update(&mut self, sample: &ImuSample<T>) -> Result<&StepStatus<T>, FilterError> {
        // The TRIAID source refuses steps beyond its longest one: a gap restarts the filter.
        // The data resume after a gap: the filter restarts from this sample, or, when it
        // cannot start from it, is left as it was, to restart at the next.
        let (last_t, max_dt) = (self.last_t, self.config.triaid.max_dt);
        if let Some(r) =
            crate::common::restart_after_gap(self, |f| &mut f.gap, last_t, max_dt, sample)
        {
            r?;
            return Ok(&self.status);
        }
        check_sample(sample, self.last_t, None)?;
        let Some(q) = self.q else {
            let Initial {
                nav_from_body,
                covariance,
                ..
            } = initial_triad(sample, &self.config.triaid.triad, self.config.declination)?;
            let mut source = self.source;
            source.push(sample)?;
            self.source = source;
            self.q = Some(nav_from_body);
            self.covariance = covariance;
            self.last_t = Some(sample.t);
            self.status = fresh_status(sample.t);
            return Ok(&self.status);
        };
        let mut source = self.source;
        let inc = match source.push(sample) {
            Ok(inc) => inc,
            // A degenerate frame is skipped (the next increment spans it); bad data is an error.
            Err(triaid_measurement::MeasurementError::NearlyParallel { .. }) => None,
            Err(e) => return Err(e.into()),
        };
        self.source = source;
        self.last_t = Some(sample.t);
        self.status = fresh_status(sample.t);
        if let Some(inc) = inc {
            self.q = Some(UnitQuaternion::new_normalize(
                (q * so3::exp(&inc.dtheta)).into_inner(),
            ));
            if let Some(e) = inc.endpoints {
                self.covariance = e.end_covariance();
            }
            self.status.triaid = Some(FusionOutcome::Fused {
                innovation: Vector3::zeros(),
                innovation_variance: inc.covariance.diagonal(),
                test_ratio: T::zero(),
            });
        }
        Ok(&self.status)
    }

    fn nav_from_body(&self) -> Option<UnitQuaternion<T>> {
        self.q
    }

    fn attitude_covariance(&self) -> Option<Matrix3<T>> {
        self.q.map(|_| self.covariance)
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
