//! A variant's defaults with a partial configuration laid over them (feature `toml`): the
//! keys a file gives replace the defaults' values, tables merge key by key, every other
//! setting keeps the variant's default (not the type's [`Default`]: `eskf` differs from
//! `EskfConfig::default()`). Unknown keys and wrong types are errors naming the key, and its
//! line where the text is known; optional blocks are switched off with `false` (see
//! [`crate::switch`]).
//!
//! ```
//! use triaid_filter::{Variant, VariantConfig};
//!
//! let text = "heading = false\n[gravity]\ntau = 2.0\n";
//! let VariantConfig::Eskf(c) = Variant::Eskf.default_config::<f64>().overlay_toml(text).unwrap()
//! else { unreachable!() };
//! assert!(c.heading.is_none());
//! assert_eq!(c.gravity.and_then(|g| g.tau), Some(2.0));
//! assert!(c.triaid.is_some(), "kept from the eskf variant");
//! ```

use serde::de::DeserializeOwned;
use serde::Serialize;
use triaid_measurement::Real;

use crate::VariantConfig;

/// A configuration that could not be laid over the defaults: the message names the key (and
/// its line when the text was given).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OverlayError(pub String);

impl core::fmt::Display for OverlayError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for OverlayError {}

impl<T: Real + Serialize + DeserializeOwned> VariantConfig<T> {
    /// These settings with the TOML text laid over them.
    pub fn overlay_toml(self, text: &str) -> Result<Self, OverlayError> {
        let user: toml::Table =
            toml::from_str(text).map_err(|e| OverlayError(one_line(&e.to_string())))?;
        self.overlay_with_text(user, text)
    }

    /// These settings with a table laid over them (built in code, or parsed already): errors
    /// name the key but no line.
    pub fn overlay_table(self, user: toml::Table) -> Result<Self, OverlayError> {
        self.overlay_with_text(user, "")
    }

    fn overlay_with_text(self, user: toml::Table, text: &str) -> Result<Self, OverlayError> {
        use VariantConfig as V;
        Ok(match self {
            V::Gyro(c) => V::Gyro(overlay(&c, user, text)?),
            V::Triad(c) => V::Triad(overlay(&c, user, text)?),
            V::Triaid(c) => V::Triaid(overlay(&c, user, text)?),
            V::Madgwick(c) => V::Madgwick(overlay(&c, user, text)?),
            V::Mahony(c) => V::Mahony(overlay(&c, user, text)?),
            V::Eskf(c) => V::Eskf(overlay(&c, user, text)?),
        })
    }
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Lays the table `user` over the serialised `defaults` and deserialises the result (any
/// configuration type; `text` is the table's source, for the line of an unknown key).
///
/// Done twice. Through TOML first, for errors that name the key (and its line). TOML has no
/// null: an optional setting of this crate that is off is written `false` ([`crate::switch`]),
/// but one of another crate's types (`triaid-measurement`'s) would be absent and come back as
/// its type's default; the configuration itself is therefore built through JSON, where
/// `None` stays `null`. (JSON has no non-finite numbers: a default of NaN or infinity would
/// fail here, which the tests would show.)
pub fn overlay<C>(defaults: &C, user: toml::Table, text: &str) -> Result<C, OverlayError>
where
    C: Serialize + DeserializeOwned,
{
    let mut base = match toml::Value::try_from(defaults) {
        Ok(toml::Value::Table(t)) => t,
        _ => toml::Table::new(),
    };
    merge(&mut base, user.clone());
    toml::Value::Table(base).try_into::<C>().map_err(|e| {
        let msg = one_line(&e.to_string());
        // Name the line of an unknown key where it can be found.
        let line = msg
            .split('`')
            .nth(1)
            .and_then(|key| {
                text.lines().position(|l| {
                    let l = l.trim_start();
                    l.starts_with(key) && l[key.len()..].trim_start().starts_with('=')
                })
            })
            .map(|i| format!("line {}: ", i + 1))
            .unwrap_or_default();
        OverlayError(format!("{line}{msg}"))
    })?;
    let json_err = |e: serde_json::Error| OverlayError(one_line(&e.to_string()));
    let mut base = serde_json::to_value(defaults).map_err(json_err)?;
    merge_json(&mut base, serde_json::to_value(&user).map_err(json_err)?);
    serde_json::from_value(base).map_err(json_err)
}

/// Tables merge key by key; any other value (a `false` over a table too) replaces.
fn merge(base: &mut toml::Table, user: toml::Table) {
    for (k, v) in user {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(u)) => merge(b, u),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

fn merge_json(base: &mut serde_json::Value, user: serde_json::Value) {
    match (base, user) {
        (serde_json::Value::Object(b), serde_json::Value::Object(u)) => {
            for (k, v) in u {
                match b.get_mut(&k) {
                    Some(slot) => merge_json(slot, v),
                    None => {
                        b.insert(k, v);
                    }
                }
            }
        }
        (slot, v) => *slot = v,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{presets, EskfConfig, Variant};

    fn eskf(v: Variant, text: &str) -> Result<EskfConfig<f64>, OverlayError> {
        match v.default_config::<f64>().overlay_toml(text)? {
            VariantConfig::Eskf(c) => Ok(c),
            other => panic!("not an ESKF: {other:?}"),
        }
    }

    #[test]
    fn the_magnetometer_noise_in_field_units_has_a_name_that_says_so() {
        // The heading's magnetometer noise is a fraction of the field norm; under its old
        // name (a µT figure) a file would have meant 0.7 field norms: it is refused instead.
        let err = eskf(Variant::Eskf, "[heading]\nmag_noise_std = 0.7\n").unwrap_err();
        assert!(err.0.contains("mag_noise_std"), "{err}");
        let c = eskf(Variant::Eskf, "[heading]\nmag_noise_relative = 0.02\n").unwrap();
        assert_eq!(c.heading.unwrap().mag_noise_relative, 0.02);
    }

    #[test]
    fn a_sustained_acceleration_is_declared_as_a_spectrum_and_checked() {
        let text = "[gravity]\nsustained_acceleration = { std = 0.5, bandwidth_hz = 0.2 }\n";
        let c = eskf(Variant::Eskf, text).unwrap();
        let a = c.gravity.unwrap().sustained_acceleration.unwrap();
        assert_eq!((a.std, a.bandwidth_hz), (0.5, 0.2));
        c.validate().unwrap();
        // What a 3 s low-pass keeps of it: atan(x) / x of its variance, x = 2 pi 3 s 0.2 Hz.
        let x = 2.0 * core::f64::consts::PI * 3.0 * 0.2;
        assert!((a.kept_variance(3.0) - 0.25 * x.atan() / x).abs() < 1e-15);
        // Off by default, `false` keeps it off, `true` has no defaults to turn on.
        assert_eq!(
            presets::eskf::<f64>()
                .gravity
                .unwrap()
                .sustained_acceleration,
            None
        );
        let off = eskf(Variant::Eskf, "[gravity]\nsustained_acceleration = false\n").unwrap();
        assert_eq!(off, presets::eskf());
        assert!(eskf(Variant::Eskf, "[gravity]\nsustained_acceleration = true\n").is_err());
        // A negative spread or a bandwidth that is not positive is refused, by name.
        for bad in ["std = -0.1, bandwidth_hz = 1", "std = 1, bandwidth_hz = 0"] {
            let text = format!("[gravity]\nsustained_acceleration = {{ {bad} }}\n");
            let err = eskf(Variant::Eskf, &text).unwrap().validate().unwrap_err();
            assert!(err.to_string().contains("sustained_acceleration"), "{err}");
        }
    }

    #[test]
    fn every_optional_block_can_be_switched_off_and_on() {
        let c = eskf(
            Variant::Eskf,
            "triaid = false\ngravity = false\nheading = false\nzero_rate = false\n\
             gyro_fault = false\n",
        )
        .unwrap();
        assert!(c.triaid.is_none() && c.gravity.is_none() && c.heading.is_none());
        assert!(c.zero_rate.is_none() && c.gyro_fault.is_none());
        // Everything else is the variant's.
        let base = presets::eskf::<f64>();
        assert_eq!(
            EskfConfig {
                triaid: base.triaid,
                gravity: base.gravity,
                heading: base.heading,
                zero_rate: base.zero_rate,
                gyro_fault: base.gyro_fault,
                ..c
            },
            base
        );
        // `true` turns a block the variant leaves out on with its type's defaults.
        let c = eskf(Variant::EskfGyroTriaid, "heading = true\n").unwrap();
        assert_eq!(c.heading, Some(Default::default()));
        assert!(c.gravity.is_none());
        // A table over a block that is off: on, over the block's defaults.
        let c = eskf(Variant::EskfGyroTriaid, "[gravity]\ntau = 2.0\n").unwrap();
        assert_eq!(c.gravity.and_then(|g| g.tau), Some(2.0));
        // Nested blocks and optional numbers too.
        let c = eskf(
            Variant::Eskf,
            "[gravity]\ntau = false\nexternal_acceleration = true\n[triaid]\ngate = false\n",
        )
        .unwrap();
        let g = c.gravity.unwrap();
        assert_eq!(g.tau, None);
        assert_eq!(g.external_acceleration, Some(Default::default()));
        assert_eq!(c.triaid.unwrap().gate, None);
        let c = eskf(Variant::Eskf, "[triaid]\ngate = 7\n").unwrap();
        assert_eq!(c.triaid.unwrap().gate, Some(7.0));
    }

    #[test]
    fn the_field_reference_relearning_can_be_switched_off() {
        // On in every variant; `false` (or no number) means never re-learn.
        let base = presets::eskf::<f64>();
        assert!(base.mag_disturbance.relearn_after.is_some());
        let c = eskf(Variant::Eskf, "[mag_disturbance]\nrelearn_after = false\n").unwrap();
        assert_eq!(c.mag_disturbance.relearn_after, None);
        // The rest of the block, and everything else, is the variant's.
        let mut want = base;
        want.mag_disturbance.relearn_after = None;
        assert_eq!(c, want);
        // On again with a number; `true` says nothing, as for any number.
        let c = eskf(Variant::Eskf, "[mag_disturbance]\nrelearn_after = 5.0\n").unwrap();
        assert_eq!(c.mag_disturbance.relearn_after, Some(5.0));
        let err = eskf(Variant::Eskf, "[mag_disturbance]\nrelearn_after = true\n")
            .unwrap_err()
            .0;
        assert!(err.contains("relearn_after"), "{err}");
        // Off survives a round trip through TOML, over a variant where it is on.
        let text = toml::to_string(&want).unwrap();
        assert!(text.contains("relearn_after = false"), "{text}");
        assert_eq!(eskf(Variant::Eskf, &text).unwrap(), want);
    }

    #[test]
    fn a_switch_takes_false_true_or_settings_and_nothing_else() {
        let err = eskf(Variant::Eskf, "heading = 3\n").unwrap_err().0;
        assert!(
            err.contains("heading") && err.contains("false (off)"),
            "{err}"
        );
        // A number that is on is its number: `true` says nothing.
        let err = eskf(Variant::Eskf, "[triaid]\ngate = true\n")
            .unwrap_err()
            .0;
        assert!(err.contains("gate"), "{err}");
        let err = eskf(Variant::Eskf, "[heading]\nnoise = 1.0\n")
            .unwrap_err()
            .0;
        assert!(
            err.contains("line 2") && err.contains("unknown field `noise`"),
            "{err}"
        );
    }

    #[test]
    fn switched_off_settings_survive_a_round_trip_through_toml() {
        for v in Variant::ALL {
            let c = v.default_config::<f64>();
            let text = match c {
                VariantConfig::Eskf(e) => toml::to_string(&e).unwrap(),
                VariantConfig::Gyro(e) => toml::to_string(&e).unwrap(),
                VariantConfig::Triad(e) => toml::to_string(&e).unwrap(),
                VariantConfig::Triaid(e) => toml::to_string(&e).unwrap(),
                VariantConfig::Madgwick(e) => toml::to_string(&e).unwrap(),
                VariantConfig::Mahony(e) => toml::to_string(&e).unwrap(),
            };
            // Over the defaults of another variant, the text gives this one back.
            let other = Variant::ALL[(v as usize + 1) % Variant::ALL.len()];
            let base = match (c, other.default_config::<f64>()) {
                (VariantConfig::Eskf(_), VariantConfig::Eskf(o)) => VariantConfig::Eskf(o),
                _ => c,
            };
            assert_eq!(base.overlay_toml(&text).unwrap(), c, "{v}: {text}");
        }
        // `eskf-gyro-triaid` leaves gravity and heading out: written `false`.
        let text = toml::to_string(&presets::eskf_gyro_triaid::<f64>()).unwrap();
        assert!(text.contains("gravity = false") && text.contains("heading = false"));
    }

    #[test]
    fn the_sensor_crate_options_are_switched_like_the_filter_options() {
        // The step limit of the gyro and TRIAID sources and the quantisation of a vector
        // sensor live in triaid-measurement: `false` there too, not a type error.
        let base = presets::eskf::<f64>();
        assert!(base.gyro.max_dt.is_some());
        assert!(base.init.accel_noise.quantisation_step.is_some());
        let c = eskf(
            Variant::Eskf,
            "[gyro]\nmax_dt = false\n[init.accel_noise]\nquantisation_step = false\n",
        )
        .unwrap();
        let mut want = base;
        want.gyro.max_dt = None;
        want.init.accel_noise.quantisation_step = None;
        assert_eq!(c, want);
        let text = toml::to_string(&want).unwrap();
        assert!(text.contains("max_dt = false"), "{text}");
        assert_eq!(eskf(Variant::Eskf, &text).unwrap(), want);
        // On again with a number; a step left out of a written noise model is none.
        let c = eskf(
            Variant::Eskf,
            "[gyro]\nmax_dt = 0.5\n[init.mag_noise]\nnoise_std = 0.3\n",
        )
        .unwrap();
        assert_eq!(c.gyro.max_dt, Some(0.5));
        assert_eq!(c.init.mag_noise.noise_std, 0.3);
        assert_eq!(c.init.mag_noise.quantisation_step, None);
        let err = eskf(Variant::Eskf, "[gyro]\nmax_dt = true\n")
            .unwrap_err()
            .0;
        assert!(err.contains("max_dt"), "{err}");
        // The TRIAID source's own limit, in the frames-only filter.
        let VariantConfig::Triaid(t) = Variant::Triaid
            .default_config::<f64>()
            .overlay_toml("[triaid]\nmax_dt = false\n")
            .unwrap()
        else {
            panic!("not the TRIAID filter")
        };
        assert_eq!(t.triaid.max_dt, None);
    }

    #[test]
    fn the_overlay_is_generic_over_the_scalar() {
        let VariantConfig::Eskf(c) = Variant::Eskf
            .default_config::<f32>()
            .overlay_toml("heading = false\n[gravity]\nnoise_std = 0.5\n")
            .unwrap()
        else {
            panic!("not an ESKF")
        };
        assert!(c.heading.is_none());
        assert_eq!(c.gravity.unwrap().noise_std, 0.5f32);
    }
}
