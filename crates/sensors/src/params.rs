//! Parameter sets from the datasheets: L3G4200D (gyroscope), ADXL345 (accelerometer),
//! HMC5883L (magnetometer), and the RION AH100B module that combines them.
//!
//! Every figure cites its source line in `shared/research/sensors.md` ("§2 L3G4200D: ..."
//! quotes the note's summary of the datasheet; "§1.2" is the AH100B datasheet table; "§3" are
//! the note's suggested values, which are the note's own derivations, not a datasheet's).
//! Where a datasheet gives a ± limit rather than a standard deviation, the choice made is
//! stated: *typical* values are used as 1 σ, *limits* (min/max) as 3 σ.
//!
//! Units: gyroscope rad/s, accelerometer m/s², magnetometer µT; all per axis of the sensor's
//! own frame.

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::error_model::{
    Bandwidth, BiasInstability, MagneticErrorParams, ParamsError, TriadErrorParams,
};

/// Standard gravity, m/s² per g ([`triaid_measurement::STANDARD_GRAVITY`]; the unit `g` of
/// the ADXL345 and the AH100B). The AH100B's ROS driver multiplies by 9.8; this crate uses the
/// exact standard value.
pub use triaid_measurement::STANDARD_GRAVITY;
/// One gauss in µT.
pub const GAUSS_IN_UT: f64 = 100.0;
const DEG: f64 = std::f64::consts::PI / 180.0;

/// ST L3G4200D MEMS gyroscope (Doc ID 17116 Rev 3), at full scale 2000 dps, ODR 100 Hz.
pub struct L3g4200d;

impl L3g4200d {
    /// Raw chip (not calibrated), rad/s.
    ///
    /// - noise density 0.03 dps/√Hz: §2 L3G4200D "Rate noise density 0.03 dps/√Hz (at BW = 50 Hz)";
    /// - turn-on bias σ 25 dps: §2 "Zero-rate level ±10/±15/±75 dps (FS 250/500/2000)", the
    ///   ±75 dps limit taken as 3 σ;
    /// - scale factor σ 2/3 %: §2 "Sensitivity drift: ±2% from −40 to +85 °C" as 3 σ;
    /// - resolution 70 mdps: §2 "±250/500/2000 dps at 8.75/17.50/70 mdps/digit";
    /// - range ±2000 dps: same line;
    /// - low-pass: one pole at 25 Hz: §2 table "ODR 100 Hz | cut-off choices 12.5 / 25 Hz";
    /// - no bias instability, random walk or cross-axis figure is in the datasheet.
    pub fn gyro() -> TriadErrorParams {
        TriadErrorParams {
            noise_density: Some(Vector3::repeat(0.03 * DEG)),
            turn_on_bias_std: Some(Vector3::repeat(75.0 / 3.0 * DEG)),
            scale_factor_std: Some(Vector3::repeat(0.02 / 3.0)),
            bandwidth: Some(Bandwidth::OnePole { cutoff_hz: 25.0 }),
            resolution: Some(0.070 * DEG),
            range: Some(2000.0 * DEG),
            ..Default::default()
        }
    }
}

/// Analog Devices ADXL345 accelerometer (Rev E), ±2 g, full resolution, ODR 100 Hz.
pub struct Adxl345;

impl Adxl345 {
    /// Raw chip, m/s².
    ///
    /// - noise density 290/290/430 µg/√Hz (x/y/z): §2 ADXL345 "Noise density is 290 µg/√Hz
    ///   (X/Y) and 430 µg/√Hz (Z)" (at ODR 100 Hz this gives 2.9/4.3 mg rms, the datasheet's
    ///   "0.75 LSB rms (X/Y, ≈2.9 mg) and 1.1 LSB rms (Z, ≈4.3 mg)");
    /// - turn-on bias σ 35/35/40 mg: §2 "Typical deviation from ideal is ±35 mg (X/Y) and
    ///   ±40 mg (Z)" (typical as 1 σ);
    /// - bias instability 0.1 mg, τ = 100 s: §2 "The Allan floor is about 100 µg"; τ from §3
    ///   gnss-ins-sim "τ = 100 s";
    /// - scale factor σ 1 %: §2 "deviation from ideal ±1%" (typical as 1 σ);
    /// - cross-axis σ 1 %: §2 "cross-axis ±1%";
    /// - bandwidth: decimation, §2 "Bandwidth = ODR/2 (−3 dB), made by decimation";
    /// - resolution 3.9 mg: §2 "256 LSB/g (230–282), i.e. 3.9 mg/LSB";
    /// - range ±2 g: §2 "Ranges: ±2/4/8/16 g".
    pub fn accel() -> TriadErrorParams {
        let mg = 1e-3 * STANDARD_GRAVITY;
        TriadErrorParams {
            noise_density: Some(Vector3::new(290e-3, 290e-3, 430e-3) * mg),
            turn_on_bias_std: Some(Vector3::new(35.0, 35.0, 40.0) * mg),
            bias_instability: Some(BiasInstability {
                instability: Vector3::repeat(0.1 * mg),
                correlation_time: 100.0,
            }),
            scale_factor_std: Some(Vector3::repeat(0.01)),
            cross_axis_std: Some(0.01),
            bandwidth: Some(Bandwidth::Decimation),
            resolution: Some(3.9 * mg),
            range: Some(2.0 * STANDARD_GRAVITY),
            ..Default::default()
        }
    }
}

/// Honeywell HMC5883L magnetometer (Form 900405 Rev E).
pub struct Hmc5883l;

impl Hmc5883l {
    /// Raw chip at gain code `gain` (0..=7) and continuous output rate `output_rate_hz`, µT.
    ///
    /// - resolution and range per gain: §2 HMC5883L table (e.g. GN 4: "±4.0 G | 440 LSB/G |
    ///   2.27 mG/LSB"); the range is the table's recommended range;
    /// - white noise 0.2 µT (1 σ per sample): §2 "Noise floor: 2 mG (0.2 µT) 1σ at GN = 0, no
    ///   averaging"; turned into a density `0.2 / sqrt(output_rate_hz)` µT/√Hz so that each
    ///   sample at the chip's rate has σ = 0.2 µT;
    /// - gain error σ 5/3 %: §2 "gain tolerance ±5%" as 3 σ;
    /// - cross-axis σ 0.2 %: §2 "cross-axis ±0.2% FS/G" (typical as 1 σ);
    /// - output rate: §2 "continuous-mode ODR 0.75, 1.5, 3, 7.5, 15 (default), 30 or 75 Hz";
    /// - no bandwidth figure: §2 "no analogue bandwidth is given", so each sample is
    ///   instantaneous.
    ///
    /// Returns an error for a gain code above 7 or a non-positive rate.
    pub fn mag(gain: u8, output_rate_hz: f64) -> Result<MagneticErrorParams, ParamsError> {
        // (range G, resolution mG/LSB) per gain code, §2 HMC5883L table.
        const TABLE: [(f64, f64); 8] = [
            (0.88, 0.73),
            (1.3, 0.92),
            (1.9, 1.22),
            (2.5, 1.52),
            (4.0, 2.27),
            (4.7, 2.56),
            (5.6, 3.03),
            (8.1, 4.35),
        ];
        let &(range_g, res_mg) = TABLE.get(usize::from(gain)).ok_or(ParamsError::Invalid {
            field: "gain",
            reason: "must be 0..=7",
        })?;
        if !(output_rate_hz.is_finite() && output_rate_hz > 0.0) {
            return Err(ParamsError::Invalid {
                field: "output_rate_hz",
                reason: "must be finite and positive",
            });
        }
        Ok(MagneticErrorParams {
            sensor: TriadErrorParams {
                noise_density: Some(Vector3::repeat(0.2 / output_rate_hz.sqrt())),
                scale_factor_std: Some(Vector3::repeat(0.05 / 3.0)),
                cross_axis_std: Some(0.002),
                resolution: Some(res_mg * 1e-3 * GAUSS_IN_UT),
                range: Some(range_g * GAUSS_IN_UT),
                ..Default::default()
            },
            output_rate_hz: Some(output_rate_hz),
            ..Default::default()
        })
    }
}

/// The RION AH100B module: the three chips after the module's calibration, at its output
/// rate, with its stated ranges, resolutions and bandwidths. Serde-able; `Default` is the
/// calibrated module described below.
///
/// Frames: the error models act in the *module* frame (z down: level and still, the
/// accelerometer reads −1 g on z; §1.3 "Inferred axis convention"). The project's body frame
/// is reached by the explicit rotation `body_from_module` (default: π about x, i.e.
/// forward-right-down to forward-left-up, so a level module has `nav_from_body` = a pure
/// heading rotation and reads +g on body z).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Ah100b {
    /// Output rate, Hz. Default 100: §1.2 "100 Hz dynamic response; output rate settable"
    /// (the paper's unit ran at 100 Hz).
    pub output_rate_hz: f64,
    /// Gyroscope, rad/s (module frame). Default: the L3G4200D chip after the module's gyro-zero
    /// calibration:
    /// - noise density 0.03 dps/√Hz (§2 L3G4200D);
    /// - turn-on bias residual σ 0.1 dps (§1.2 "resolution <0.1 °/s", the zero calibration
    ///   cannot do better than one output step);
    /// - bias instability 30 °/h, τ = 200 s: §3 "After the module's bias tracking, use
    ///   B ≈ 10–50 °/h with τ ≈ 100–300 s; the AH100B spec bounds it at <200 °/h" (midpoints);
    /// - no rate random walk (§3 "K of order 10⁻³ °/s/√s, or omit");
    /// - scale factor σ 2/3 % (§2 "Sensitivity drift ±2%", as 3 σ);
    /// - resolution 70 mdps (§2, FS 2000; the module's "<0.1 °/s" of §1.2 agrees);
    /// - range ±2000 dps (§1.2 "gyro ±2000 °/s");
    /// - one-pole low-pass at 40 Hz (§1.2 "bandwidth 40 Hz").
    pub gyro: TriadErrorParams,
    /// Accelerometer, m/s² (module frame). Default: the ADXL345 after six-face calibration:
    /// - noise density 290/290/430 µg/√Hz (§2 ADXL345);
    /// - turn-on bias residual σ 3 mg (§3 "calibrated 6-face → a few mg");
    /// - bias instability 0.1 mg, τ = 100 s (§2 "Allan floor is about 100 µg");
    /// - no scale or cross-axis error (removed by the six-face calibration);
    /// - resolution 3.9 mg (§2 "3.9 mg/LSB"; the module's "<10 mg" of §1.2 agrees);
    /// - range ±2 g (§1.2 "accelerometer ±2 g");
    /// - one-pole low-pass at 37 Hz (§1.2 "bandwidth 37 Hz").
    pub accel: TriadErrorParams,
    /// Magnetometer, µT (module frame). Default: the HMC5883L at gain 4 after the module's
    /// compass calibration:
    /// - noise 0.2 µT per sample (§2 "Noise floor: 2 mG (0.2 µT) 1σ");
    /// - resolution 0.227 µT, range ±400 µT (§2 GN 4 "±4.0 G | 2.27 mG/LSB"; §1.2 "±4 gauss,
    ///   resolution <2.5 mgauss");
    /// - output rate 75 Hz, the highest continuous rate (§2 "ODR ... 30 or 75 Hz"), held
    ///   between updates at the 100 Hz output (§3 "the module must repeat or interpolate
    ///   magnetometer samples (an inference)");
    /// - no hard/soft iron or gain error (§1.2 "two-stage compass rotation" calibration
    ///   removes them); the module's "bandwidth 50 Hz" (§1.2) is above the 37.5 Hz Nyquist
    ///   of 75 Hz sampling and is not modelled further.
    pub mag: MagneticErrorParams,
    /// Module units per µT of the magnetometer output (the module sends a unitless field).
    /// Default 200 / 54.85 = 3.646: §1.2 "After calibration the field magnitude should read
    /// about 200" at the 54.85 µT of Changchun (§4, WMM2020). An inference; the byte-sheet
    /// example of §1.3 has magnitude 197.
    pub mag_units_per_ut: f64,
    /// Mounting: the rotation taking module-frame vectors to body-frame vectors
    /// (`v_body = body_from_module * v_module`). Default π about x (see the type's doc).
    pub body_from_module: UnitQuaternion<f64>,
}

/// A full-scale setting of the L3G4200D gyro (§2: "±250/500/2000 dps at 8.75/17.50/70
/// mdps/digit"); the module ships at 2000 dps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum GyroFullScale {
    /// ±250 dps, 8.75 mdps per digit.
    Dps250,
    /// ±500 dps, 17.5 mdps per digit.
    Dps500,
    /// ±2000 dps, 70 mdps per digit.
    Dps2000,
}

impl GyroFullScale {
    /// The setting of a range in dps (250, 500 or 2000).
    pub fn from_dps(dps: u32) -> Option<Self> {
        match dps {
            250 => Some(Self::Dps250),
            500 => Some(Self::Dps500),
            2000 => Some(Self::Dps2000),
            _ => None,
        }
    }

    /// The range, rad/s.
    pub fn range(self) -> f64 {
        DEG * match self {
            Self::Dps250 => 250.0,
            Self::Dps500 => 500.0,
            Self::Dps2000 => 2000.0,
        }
    }

    /// One output step, rad/s.
    pub fn resolution(self) -> f64 {
        DEG * match self {
            Self::Dps250 => 8.75e-3,
            Self::Dps500 => 17.5e-3,
            Self::Dps2000 => 70e-3,
        }
    }
}

impl Ah100b {
    /// The module with its gyro at full-scale setting `fs` (range and output step).
    pub fn with_gyro_full_scale(mut self, fs: GyroFullScale) -> Self {
        self.gyro.range = Some(fs.range());
        self.gyro.resolution = Some(fs.resolution());
        self
    }
}

impl Default for Ah100b {
    fn default() -> Self {
        let mg = 1e-3 * STANDARD_GRAVITY;
        let gyro = TriadErrorParams {
            noise_density: Some(Vector3::repeat(0.03 * DEG)),
            turn_on_bias_std: Some(Vector3::repeat(0.1 * DEG)),
            bias_instability: Some(BiasInstability {
                instability: Vector3::repeat(30.0 / 3600.0 * DEG),
                correlation_time: 200.0,
            }),
            scale_factor_std: Some(Vector3::repeat(0.02 / 3.0)),
            bandwidth: Some(Bandwidth::OnePole { cutoff_hz: 40.0 }),
            resolution: Some(0.070 * DEG),
            range: Some(2000.0 * DEG),
            ..Default::default()
        };
        let accel = TriadErrorParams {
            noise_density: Some(Vector3::new(290e-3, 290e-3, 430e-3) * mg),
            turn_on_bias_std: Some(Vector3::repeat(3.0 * mg)),
            bias_instability: Some(BiasInstability {
                instability: Vector3::repeat(0.1 * mg),
                correlation_time: 100.0,
            }),
            bandwidth: Some(Bandwidth::OnePole { cutoff_hz: 37.0 }),
            resolution: Some(3.9 * mg),
            range: Some(2.0 * STANDARD_GRAVITY),
            ..Default::default()
        };
        let odr = 75.0;
        let mag = MagneticErrorParams {
            sensor: TriadErrorParams {
                noise_density: Some(Vector3::repeat(0.2 / f64::sqrt(odr))),
                resolution: Some(0.227),
                range: Some(4.0 * GAUSS_IN_UT),
                ..Default::default()
            },
            output_rate_hz: Some(odr),
            ..Default::default()
        };
        Self {
            output_rate_hz: 100.0,
            gyro,
            accel,
            mag,
            mag_units_per_ut: 200.0 / 54.85,
            body_from_module: UnitQuaternion::from_axis_angle(
                &Vector3::x_axis(),
                std::f64::consts::PI,
            ),
        }
    }
}

impl Ah100b {
    /// A noiseless, error-free module (ideal sampler, no quantisation or saturation), for
    /// tests of geometry.
    pub fn ideal() -> Self {
        Self {
            gyro: TriadErrorParams::default(),
            accel: TriadErrorParams::default(),
            mag: MagneticErrorParams::default(),
            ..Self::default()
        }
    }

    /// The raw chips (uncalibrated turn-on biases, scale and cross-axis errors) at the
    /// module's rate: [`L3g4200d::gyro`] (with the module's 40 Hz bandwidth replaced by the
    /// chip's 25 Hz), [`Adxl345::accel`], [`Hmc5883l::mag`] at gain 4, 75 Hz.
    pub fn raw_chips() -> Self {
        Self {
            gyro: L3g4200d::gyro(),
            accel: Adxl345::accel(),
            mag: Hmc5883l::mag(4, 75.0).unwrap_or_default(),
            ..Self::default()
        }
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), ParamsError> {
        if !(self.output_rate_hz.is_finite() && self.output_rate_hz > 0.0) {
            return Err(ParamsError::Invalid {
                field: "output_rate_hz",
                reason: "must be finite and positive",
            });
        }
        if !(self.mag_units_per_ut.is_finite() && self.mag_units_per_ut > 0.0) {
            return Err(ParamsError::Invalid {
                field: "mag_units_per_ut",
                reason: "must be finite and positive",
            });
        }
        self.gyro.validate()?;
        self.accel.validate()?;
        self.mag.validate()
    }

    /// The output period, s.
    pub fn period(&self) -> f64 {
        1.0 / self.output_rate_hz
    }
}
