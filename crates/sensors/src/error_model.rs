//! Composable error model of one three-axis sensor (gyroscope, accelerometer, magnetometer).
//!
//! The chain, applied in this order in the sensor's own axes (the module frame for the
//! AH100B), with `x` the true value in the sensor's unit:
//!
//! 1. magnetometer only: soft and hard iron, `x <- soft_iron * x + hard_iron`;
//! 2. sensitivity: `x <- (I + diag(scale) + cross_axis) * x`, with the scale factor and the
//!    cross-axis matrix drawn once at turn-on (plus any fixed part);
//! 3. bias: `x <- x + b0 + b_gm(t) + b_rw(t)`: turn-on bias `b0` (fixed part plus a draw),
//!    bias instability `b_gm` (first-order Gauss-Markov), rate random walk `b_rw`;
//! 4. white noise of density `N` (unit/√Hz) at the simulation step `dt_sub`:
//!    standard deviation `N / sqrt(dt_sub)` per sub-sample;
//! 5. bandwidth: a one-pole low-pass at `cutoff_hz` run on the sub-samples (the chip's
//!    filter), followed by the mean of its sub-samples over the output period (the
//!    decimation to the output rate; taking the last sub-sample instead would alias the
//!    filter's tail above ODR/2 back into the band and raise the low-frequency noise density,
//!    by 13 % for 40 Hz at 100 Hz); or the mean alone (decimation to ODR/2, as the ADXL345
//!    does); or none (the last sub-sample). Either way the white-noise density at low
//!    frequencies, which an Allan deviation reads, is the configured one;
//! 6. quantisation to a multiple of the resolution (rounding), then saturation at `±range`.
//!
//! Every process is driven by its own seeded ChaCha8 stream (see [`SensorRng`]), so a seed gives
//! the same samples on every machine.

use nalgebra::{Matrix3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

/// The random-number generator of all simulations: ChaCha8, seeded from a `u64` and a stream
/// number. ChaCha8 is specified bit for bit, so a seed gives the same numbers on every
/// machine and with every version of `rand_chacha` 0.3 (unlike `rand::rngs::StdRng`). Normal
/// draws use `rand_distr::StandardNormal` (ziggurat).
#[derive(Debug, Clone)]
pub struct SensorRng(ChaCha8Rng);

impl SensorRng {
    /// The generator for `seed` and `stream` (different streams are independent).
    pub fn new(seed: u64, stream: u64) -> Self {
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        r.set_stream(stream);
        Self(r)
    }

    /// A standard normal draw.
    pub fn normal(&mut self) -> f64 {
        self.0.sample(StandardNormal)
    }

    /// Three independent standard normal draws.
    pub fn normal3(&mut self) -> Vector3<f64> {
        Vector3::new(self.normal(), self.normal(), self.normal())
    }

    /// A uniform draw in `[0, 1)`.
    pub fn uniform(&mut self) -> f64 {
        self.0.gen::<f64>()
    }
}

/// Bias instability as a first-order Gauss-Markov process.
///
/// `instability` is the figure read from an Allan plot (the flat part, i.e. the curve's
/// extremum divided by 0.664, as datasheets and IEEE Std 952 read it). The Gauss-Markov
/// process's standard deviation is chosen so that its own Allan deviation peaks at
/// `0.664 * instability` (the peak lies at about `1.89 * correlation_time`); see
/// [`BiasInstability::gauss_markov_std`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BiasInstability {
    /// Bias instability per axis, sensor unit (rad/s, m/s², µT).
    pub instability: Vector3<f64>,
    /// Correlation time of the Gauss-Markov process, s.
    pub correlation_time: f64,
}

/// Allan variance of a unit-variance first-order Gauss-Markov process at `x = tau / T`:
/// `(2x - 3 + 4 e^-x - e^-2x) / x²`.
pub fn gauss_markov_allan_variance(x: f64) -> f64 {
    if x < 1e-2 {
        // Series (the closed form cancels badly for small x): 2x/3 - x²/2 + 7x³/30 (a random walk for tau << T).
        return 2.0 * x / 3.0 - x * x / 2.0 + 7.0 * x * x * x / 30.0;
    }
    (2.0 * x - 3.0 + 4.0 * (-x).exp() - (-2.0 * x).exp()) / (x * x)
}

/// The maximum over `x = tau/T` of the Allan deviation of a unit-variance Gauss-Markov process
/// and where it lies: `(peak deviation, x)`, about `(0.6174, 1.893)`.
pub fn gauss_markov_allan_peak() -> (f64, f64) {
    // Golden-section search on the unimodal curve.
    let (mut a, mut b) = (0.1f64, 20.0f64);
    let g = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..100 {
        let c = b - g * (b - a);
        let d = a + g * (b - a);
        if gauss_markov_allan_variance(c) > gauss_markov_allan_variance(d) {
            b = d;
        } else {
            a = c;
        }
    }
    let x = 0.5 * (a + b);
    (gauss_markov_allan_variance(x).sqrt(), x)
}

impl BiasInstability {
    /// The standard deviation of the Gauss-Markov process per axis, sensor unit:
    /// `0.664 * instability / peak`, with `peak` from [`gauss_markov_allan_peak`].
    pub fn gauss_markov_std(&self) -> Vector3<f64> {
        self.instability * (0.664 / gauss_markov_allan_peak().0)
    }
}

/// How the sensor limits its bandwidth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Bandwidth {
    /// A one-pole (first-order) low-pass at `cutoff_hz` (−3 dB, Hz), run at the simulation's
    /// sub-sample rate (which must be well above the cut-off), then averaged over each output
    /// period.
    OnePole {
        /// −3 dB cut-off frequency, Hz.
        cutoff_hz: f64,
    },
    /// The mean over each output period (box-car decimation to ODR/2, the ADXL345's
    /// "bandwidth = ODR/2").
    Decimation,
}

/// Error parameters of one three-axis sensor, all in the sensor's unit (`u`: rad/s for a
/// gyroscope, m/s² for an accelerometer, µT for a magnetometer), per axis of the sensor's
/// frame. `None` switches a term off. `Default` is a perfect sensor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TriadErrorParams {
    /// White-noise density, u/√Hz (gyro: angle random walk in rad/s/√Hz = rad/√s; accel:
    /// velocity random walk in m/s²/√Hz). The per-sample standard deviation at step `dt` is
    /// `density / sqrt(dt)`.
    pub noise_density: Option<Vector3<f64>>,
    /// Fixed turn-on bias, u. Default zero.
    pub bias: Vector3<f64>,
    /// Standard deviation of the turn-on bias drawn once per run, u.
    pub turn_on_bias_std: Option<Vector3<f64>>,
    /// Bias instability (first-order Gauss-Markov).
    pub bias_instability: Option<BiasInstability>,
    /// Rate random walk: density of the white noise driving the bias, u·√Hz (u/√s, i.e. the
    /// bias grows by `K * sqrt(t)` standard deviation).
    pub rate_random_walk: Option<Vector3<f64>>,
    /// Fixed scale-factor error, fraction (0.01 = +1 %). Default zero.
    pub scale_factor: Vector3<f64>,
    /// Standard deviation of the scale-factor error drawn once per run, fraction.
    pub scale_factor_std: Option<Vector3<f64>>,
    /// Fixed cross-axis coupling (misalignment and non-orthogonality), a matrix added to the
    /// identity; its diagonal should be zero (scale errors belong in `scale_factor`).
    /// Small-angle: an off-diagonal entry of 0.01 is a coupling of 1 % (0.57 deg). Default
    /// zero.
    pub cross_axis: Matrix3<f64>,
    /// Standard deviation of each off-diagonal cross-axis term drawn once per run, fraction
    /// (= rad of misalignment for small angles).
    pub cross_axis_std: Option<f64>,
    /// Bandwidth limit; `None` for an ideal sampler (white noise then has the standard
    /// deviation `density / sqrt(output period)`).
    pub bandwidth: Option<Bandwidth>,
    /// Quantisation step (one LSB), u.
    pub resolution: Option<f64>,
    /// Saturation: outputs are clipped to `±range`, u.
    pub range: Option<f64>,
}

impl Default for TriadErrorParams {
    fn default() -> Self {
        Self {
            noise_density: None,
            bias: Vector3::zeros(),
            turn_on_bias_std: None,
            bias_instability: None,
            rate_random_walk: None,
            scale_factor: Vector3::zeros(),
            scale_factor_std: None,
            cross_axis: Matrix3::zeros(),
            cross_axis_std: None,
            bandwidth: None,
            resolution: None,
            range: None,
        }
    }
}

/// Why a parameter set was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ParamsError {
    /// A value is out of range.
    #[error("invalid parameter {field}: {reason}")]
    Invalid {
        /// The field's name.
        field: &'static str,
        /// What is wrong.
        reason: &'static str,
    },
}

fn check_nonneg(v: &Vector3<f64>, field: &'static str) -> Result<(), ParamsError> {
    if v.iter().all(|x| x.is_finite() && *x >= 0.0) {
        Ok(())
    } else {
        Err(ParamsError::Invalid {
            field,
            reason: "must be finite and non-negative",
        })
    }
}

fn check_pos(x: f64, field: &'static str) -> Result<(), ParamsError> {
    if x.is_finite() && x > 0.0 {
        Ok(())
    } else {
        Err(ParamsError::Invalid {
            field,
            reason: "must be finite and positive",
        })
    }
}

impl TriadErrorParams {
    /// Checks every field (deserialising bypasses constructors, so [`TriadSensor::new`]
    /// calls this).
    pub fn validate(&self) -> Result<(), ParamsError> {
        let opt = |v: &Option<Vector3<f64>>, f| v.as_ref().map_or(Ok(()), |v| check_nonneg(v, f));
        opt(&self.noise_density, "noise_density")?;
        opt(&self.turn_on_bias_std, "turn_on_bias_std")?;
        opt(&self.rate_random_walk, "rate_random_walk")?;
        opt(&self.scale_factor_std, "scale_factor_std")?;
        if !(self
            .bias
            .iter()
            .chain(self.scale_factor.iter())
            .chain(self.cross_axis.iter()))
        .all(|x| x.is_finite())
        {
            return Err(ParamsError::Invalid {
                field: "bias/scale_factor/cross_axis",
                reason: "must be finite",
            });
        }
        if let Some(b) = &self.bias_instability {
            check_nonneg(&b.instability, "bias_instability.instability")?;
            check_pos(b.correlation_time, "bias_instability.correlation_time")?;
        }
        if let Some(s) = self.cross_axis_std {
            check_nonneg(&Vector3::repeat(s), "cross_axis_std")?;
        }
        if let Some(Bandwidth::OnePole { cutoff_hz }) = self.bandwidth {
            check_pos(cutoff_hz, "bandwidth.cutoff_hz")?;
        }
        if let Some(r) = self.resolution {
            check_pos(r, "resolution")?;
        }
        if let Some(r) = self.range {
            check_pos(r, "range")?;
        }
        Ok(())
    }

    /// Standard deviation per axis of the white noise at the output, for output period
    /// `dt` and `sub_steps` sub-samples per output (u), as this model generates it: noise,
    /// the bandwidth filter, but not bias processes or quantisation.
    pub fn output_noise_std(&self, dt: f64, sub_steps: usize) -> Vector3<f64> {
        let Some(n) = self.noise_density else {
            return Vector3::zeros();
        };
        let k = sub_steps.max(1) as f64;
        match self.bandwidth {
            None | Some(Bandwidth::Decimation) => n / dt.sqrt(),
            Some(Bandwidth::OnePole { .. }) => {
                n / (dt / k).sqrt() * self.output_autocorrelation_factor(dt, sub_steps, 0).sqrt()
            }
        }
    }

    /// Autocorrelation of the white-noise part of the output at `lag` output samples, as a
    /// fraction of the lag-0 value (1 at lag 0); for a model without a one-pole filter, 0 at
    /// every other lag.
    pub fn output_correlation(&self, dt: f64, sub_steps: usize, lag: usize) -> f64 {
        match self.bandwidth {
            Some(Bandwidth::OnePole { .. }) => {
                self.output_autocorrelation_factor(dt, sub_steps, lag)
                    / self.output_autocorrelation_factor(dt, sub_steps, 0)
            }
            _ => f64::from(u8::from(lag == 0)),
        }
    }

    /// Covariance between output means `lag` periods apart, in units of the sub-sample
    /// white-noise variance: the filter output is AR(1) with variance `a / (2 - a)` and
    /// lag-j correlation `(1 - a)^j`; each output is the mean of `k` consecutive values.
    fn output_autocorrelation_factor(&self, dt: f64, sub_steps: usize, lag: usize) -> f64 {
        let Some(Bandwidth::OnePole { cutoff_hz }) = self.bandwidth else {
            return 0.0;
        };
        let k = sub_steps.max(1);
        let a = one_pole_alpha(cutoff_hz, dt / k as f64);
        let v = a / (2.0 - a);
        let r = 1.0 - a;
        let mut s = 0.0;
        for i in 0..k {
            for j in 0..k {
                let d = (j + lag * k) as i64 - i as i64;
                s += r.powi(d.unsigned_abs() as i32);
            }
        }
        v * s / (k * k) as f64
    }
}

fn one_pole_alpha(cutoff_hz: f64, dt: f64) -> f64 {
    1.0 - (-2.0 * std::f64::consts::PI * cutoff_hz * dt).exp()
}

/// Magnetometer-only terms on top of [`TriadErrorParams`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MagneticErrorParams {
    /// The sensor error chain (unit µT).
    pub sensor: TriadErrorParams,
    /// Hard iron: a constant field added in the sensor frame, µT. Default zero.
    pub hard_iron: Vector3<f64>,
    /// Soft iron: a matrix applied to the field before the hard iron, unitless. Default
    /// identity.
    pub soft_iron: Matrix3<f64>,
    /// The magnetometer's own output data rate, Hz; `None` = a new value at every module
    /// sample. Between its samples the module repeats (holds) the last value.
    pub output_rate_hz: Option<f64>,
}

impl Default for MagneticErrorParams {
    fn default() -> Self {
        Self {
            sensor: TriadErrorParams::default(),
            hard_iron: Vector3::zeros(),
            soft_iron: Matrix3::identity(),
            output_rate_hz: None,
        }
    }
}

impl MagneticErrorParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), ParamsError> {
        self.sensor.validate()?;
        if !self
            .hard_iron
            .iter()
            .chain(self.soft_iron.iter())
            .all(|x| x.is_finite())
        {
            return Err(ParamsError::Invalid {
                field: "hard_iron/soft_iron",
                reason: "must be finite",
            });
        }
        if let Some(r) = self.output_rate_hz {
            check_pos(r, "output_rate_hz")?;
        }
        Ok(())
    }
}

/// The running state of one sensor: its turn-on draws, bias processes and filter, with its own
/// random stream.
#[derive(Debug, Clone)]
pub struct TriadSensor {
    params: TriadErrorParams,
    /// `I + diag(scale) + cross_axis`, drawn at turn-on.
    sensitivity: Matrix3<f64>,
    /// Turn-on bias, u.
    bias0: Vector3<f64>,
    /// Gauss-Markov state, u.
    gm: Vector3<f64>,
    gm_std: Vector3<f64>,
    /// Random-walk bias, u.
    rw: Vector3<f64>,
    /// One-pole filter state (`None` until the first sample).
    lp: Option<Vector3<f64>>,
    rng: SensorRng,
}

impl TriadSensor {
    /// Turns the sensor on: validates `params` and draws the turn-on terms from stream
    /// `stream` of `seed`. The Gauss-Markov bias starts from its stationary distribution.
    pub fn new(params: TriadErrorParams, seed: u64, stream: u64) -> Result<Self, ParamsError> {
        params.validate()?;
        let mut rng = SensorRng::new(seed, stream);
        let mut scale = params.scale_factor;
        if let Some(s) = params.scale_factor_std {
            scale += rng.normal3().component_mul(&s);
        }
        let mut cross = params.cross_axis;
        if let Some(s) = params.cross_axis_std {
            for i in 0..3 {
                for j in 0..3 {
                    if i != j {
                        cross[(i, j)] += s * rng.normal();
                    }
                }
            }
        }
        let sensitivity = Matrix3::identity() + Matrix3::from_diagonal(&scale) + cross;
        let mut bias0 = params.bias;
        if let Some(s) = params.turn_on_bias_std {
            bias0 += rng.normal3().component_mul(&s);
        }
        let gm_std = params
            .bias_instability
            .map_or(Vector3::zeros(), |b| b.gauss_markov_std());
        let gm = rng.normal3().component_mul(&gm_std);
        Ok(Self {
            params,
            sensitivity,
            bias0,
            gm,
            gm_std,
            rw: Vector3::zeros(),
            lp: None,
            rng,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &TriadErrorParams {
        &self.params
    }

    /// The sensitivity matrix drawn at turn-on, `I + diag(scale) + cross_axis`.
    pub fn sensitivity(&self) -> &Matrix3<f64> {
        &self.sensitivity
    }

    /// The current total bias (turn-on + Gauss-Markov + random walk), u.
    pub fn bias(&self) -> Vector3<f64> {
        self.bias0 + self.gm + self.rw
    }

    /// One output sample.
    ///
    /// `truth` holds the true values (u, sensor frame) at equally spaced sub-sample instants
    /// over the output period `dt` (s), the last one at the output instant; pass one value
    /// when the sensor has no bandwidth model. Returns the measured value, u.
    pub fn sample(&mut self, truth: &[Vector3<f64>], dt: f64) -> Vector3<f64> {
        // Bias processes advance once per output period.
        if let Some(b) = &self.params.bias_instability {
            let a = (-dt / b.correlation_time).exp();
            let w = self.rng.normal3();
            self.gm = self.gm * a + w.component_mul(&self.gm_std) * (1.0 - a * a).sqrt();
        }
        if let Some(k) = &self.params.rate_random_walk {
            self.rw += self.rng.normal3().component_mul(k) * dt.sqrt();
        }
        let bias = self.bias();
        let n = truth.len().max(1);
        let dts = dt / n as f64;
        let raw = |s: &mut Self, x: &Vector3<f64>, dt_noise: f64| -> Vector3<f64> {
            let mut v = s.sensitivity * x + bias;
            if let Some(d) = s.params.noise_density {
                v += s.rng.normal3().component_mul(&d) / dt_noise.sqrt();
            }
            v
        };
        let last = truth.last().copied().unwrap_or_else(Vector3::zeros);
        let out = match self.params.bandwidth {
            None => raw(self, &last, dt),
            Some(Bandwidth::Decimation) => {
                let mut acc = Vector3::zeros();
                for x in truth {
                    acc += raw(self, x, dts);
                }
                acc / n as f64
            }
            Some(Bandwidth::OnePole { cutoff_hz }) => {
                let a = one_pole_alpha(cutoff_hz, dts);
                let mut y = self.lp;
                let mut acc = Vector3::zeros();
                for x in truth {
                    let v = raw(self, x, dts);
                    let next = match y {
                        // Start in the filter's steady state for the first input (no
                        // transient from zero); its noise is then that of one input.
                        None => v,
                        Some(y) => y + (v - y) * a,
                    };
                    acc += next;
                    y = Some(next);
                }
                self.lp = y;
                if truth.is_empty() {
                    raw(self, &last, dts)
                } else {
                    acc / n as f64
                }
            }
        };
        self.digitise(out)
    }

    /// Quantisation (rounding to the resolution), then saturation at the range.
    pub fn digitise(&self, mut v: Vector3<f64>) -> Vector3<f64> {
        if let Some(q) = self.params.resolution {
            v = v.map(|x| (x / q).round() * q);
        }
        if let Some(r) = self.params.range {
            v = v.map(|x| x.clamp(-r, r));
        }
        // A non-finite truth stays non-finite; the model never creates NaN by itself.
        v
    }
}

/// A magnetometer: hard/soft iron, the sensor chain, and its own output rate.
#[derive(Debug, Clone)]
pub struct Magnetometer {
    params: MagneticErrorParams,
    sensor: TriadSensor,
}

impl Magnetometer {
    /// Turns the magnetometer on (see [`TriadSensor::new`]).
    pub fn new(params: MagneticErrorParams, seed: u64, stream: u64) -> Result<Self, ParamsError> {
        params.validate()?;
        Ok(Self {
            sensor: TriadSensor::new(params.sensor, seed, stream)?,
            params,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &MagneticErrorParams {
        &self.params
    }

    /// One magnetometer sample from the true field `field` (µT, sensor frame); `dt` is the
    /// magnetometer's own sample period, s.
    pub fn sample(&mut self, field: &Vector3<f64>, dt: f64) -> Vector3<f64> {
        let distorted = self.params.soft_iron * field + self.params.hard_iron;
        self.sensor.sample(&[distorted], dt)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn allan_peak_matches_the_closed_form() {
        let (p, x) = gauss_markov_allan_peak();
        assert!(
            (p - 0.61736).abs() < 1e-4 && (x - 1.893).abs() < 2e-3,
            "{p} {x}"
        );
        // Small-x series joins the closed form.
        let a = gauss_markov_allan_variance(1.0000001e-2);
        let b = gauss_markov_allan_variance(0.9999999e-2);
        assert!((a / b - 1.0).abs() < 1e-6, "{a} {b}");
    }

    /// `SensorRng::new(7, 0)`: normal -0.7753719332177971, normal -1.3834217200084091,
    /// uniform 0.7042761280364565.
    const GOLDEN: [u64; 3] = [0xbfe8cfd8cced03f8, 0xbff6227ed04031ea, 0x3fe6896e1728a492];

    #[test]
    fn same_seed_same_samples_other_seed_other_samples() {
        let p = TriadErrorParams {
            noise_density: Some(Vector3::repeat(0.01)),
            turn_on_bias_std: Some(Vector3::repeat(0.1)),
            ..Default::default()
        };
        let run = |seed| {
            let mut s = TriadSensor::new(p, seed, 0).unwrap();
            (0..10)
                .map(|_| s.sample(&[Vector3::zeros()], 0.01))
                .collect::<Vec<_>>()
        };
        assert_eq!(run(7), run(7));
        assert_ne!(run(7), run(8));
        // Golden values: ChaCha8 is specified bit for bit, so these draws are the same on
        // every machine (a change here means the random streams changed).
        let mut r = SensorRng::new(7, 0);
        let golden = [r.normal(), r.normal(), r.uniform()];
        eprintln!("golden {golden:?}");
        assert_eq!(golden.map(f64::to_bits), GOLDEN);
    }

    #[test]
    fn invalid_params_are_rejected() {
        let p = TriadErrorParams {
            resolution: Some(-1.0),
            ..Default::default()
        };
        assert!(TriadSensor::new(p, 0, 0).is_err());
        let p = TriadErrorParams {
            noise_density: Some(Vector3::new(f64::NAN, 0.0, 0.0)),
            ..Default::default()
        };
        assert!(TriadSensor::new(p, 0, 0).is_err());
    }
}
