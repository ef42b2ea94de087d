//! Filters by name: every variant of `triaid-filter` ([`VARIANT_NAMES`]) and the peer
//! filters of the build (`peer-vqf`, `peer-vqf-6d` with the `peer-vqf` feature; also
//! `peer-madgwick`, `peer-mahony` with `peers`).

use triaid_filter::{
    AnyFilter, FilterError, OverlayError, Sensor, Variant, VariantConfig, VARIANT_NAMES,
};

use crate::evaluate::DynFilter;
use crate::EvalError;

/// Names of every peer filter (all of them with the `peers` feature; the first two, VQF's,
/// with `peer-vqf` alone).
pub const PEER_NAMES: &[&str] = &["peer-vqf", "peer-vqf-6d", "peer-madgwick", "peer-mahony"];

/// The peer filters this build has.
pub fn built_peer_names() -> &'static [&'static str] {
    if cfg!(feature = "peers") {
        PEER_NAMES
    } else if cfg!(feature = "peer-vqf") {
        &PEER_NAMES[..2]
    } else {
        &[]
    }
}

/// Every filter name this build knows: the variants, then the peers it has.
pub fn filter_names() -> Vec<&'static str> {
    let mut v: Vec<&'static str> = VARIANT_NAMES.to_vec();
    v.extend_from_slice(built_peer_names());
    v
}

fn unknown(name: &str) -> EvalError {
    let mut known: Vec<String> = filter_names().iter().map(|s| s.to_string()).collect();
    if !cfg!(feature = "peers") {
        known.push("(peer-* with the `peers` feature)".into());
    }
    EvalError::UnknownFilter {
        name: name.to_string(),
        known,
    }
}

/// Turns a filter construction error into this crate's, naming the filter.
pub fn filter_error(name: &str, e: FilterError) -> EvalError {
    EvalError::Filter {
        name: name.to_string(),
        message: e.to_string(),
    }
}

/// Builds the filter `name` with its default configuration.
pub fn build_filter(name: &str) -> Result<DynFilter, EvalError> {
    build_filter_for(name, Sensor::Broad, None)
}

/// What the filters are built for: the sensor (its gyro errors and delays), and whether its
/// recordings are played backwards (`EvalOptions::reverse`), where the sensor's delays are
/// leads ([`VariantConfig::played_backwards`]).
///
/// [`EvalOptions::reverse`]: crate::evaluate::EvalOptions::reverse
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Setup {
    /// The sensor ([`VariantConfig::for_sensor`]).
    pub sensor: Sensor,
    /// The recordings are played backwards.
    pub backwards: bool,
}

impl From<Sensor> for Setup {
    fn from(sensor: Sensor) -> Self {
        Setup {
            sensor,
            backwards: false,
        }
    }
}

impl Setup {
    /// A variant's default configuration set up so.
    pub fn config(self, variant: Variant) -> VariantConfig<f64> {
        let config = variant.default_config().for_sensor(self.sensor);
        if self.backwards {
            config.played_backwards()
        } else {
            config
        }
    }
}

/// Builds the filter `name` set for `sensor` ([`VariantConfig::for_sensor`]: the ESKF
/// variants take its gyro errors), with the TOML `overlay` (its text and the file it came
/// from) laid over that when given. A peer filter keeps its own defaults and takes no
/// overlay.
pub fn build_filter_for(
    name: &str,
    sensor: Sensor,
    overlay: Option<(&str, &std::path::Path)>,
) -> Result<DynFilter, EvalError> {
    build_filter_set(name, sensor.into(), overlay)
}

/// As [`build_filter_for`], for a [`Setup`] (recordings played backwards: the ESKF variants
/// told their sensor's delays are leads, before the overlay, which can say otherwise).
pub fn build_filter_set(
    name: &str,
    setup: Setup,
    overlay: Option<(&str, &std::path::Path)>,
) -> Result<DynFilter, EvalError> {
    match (name.strip_prefix("peer-"), overlay) {
        (Some(peer), None) => build_peer(name, peer),
        _ => Ok(Box::new(any_filter_set(name, setup, overlay)?)),
    }
}

/// As [`build_filter_for`], returning the concrete [`AnyFilter`] (not a peer).
pub fn any_filter_for(
    name: &str,
    sensor: Sensor,
    overlay: Option<(&str, &std::path::Path)>,
) -> Result<AnyFilter<f64>, EvalError> {
    any_filter_set(name, sensor.into(), overlay)
}

/// As [`build_filter_set`], returning the concrete [`AnyFilter`] (not a peer).
pub fn any_filter_set(
    name: &str,
    setup: Setup,
    overlay: Option<(&str, &std::path::Path)>,
) -> Result<AnyFilter<f64>, EvalError> {
    let variant = match overlay {
        Some((_, path)) => configurable_variant(name, path)?,
        None => name.parse().map_err(|_| unknown(name))?,
    };
    let config = setup.config(variant);
    match overlay {
        Some((text, path)) => build(config.overlay_toml(text), path),
        None => config.build().map_err(|e| filter_error(name, e)),
    }
}

/// Splits a comma-separated list of names (`"eskf,gyro"`), checking each; `None` or an empty
/// list gives every filter.
pub fn parse_filter_list(list: Option<&str>) -> Result<Vec<String>, EvalError> {
    let names: Vec<String> = match list {
        Some(l) if !l.trim().is_empty() => l
            .split(',')
            .map(|s| s.trim().to_string())
            .filter(|s| !s.is_empty())
            .collect(),
        _ => filter_names().iter().map(|s| s.to_string()).collect(),
    };
    for n in &names {
        if !filter_names().contains(&n.as_str()) {
            return Err(unknown(n));
        }
    }
    Ok(names)
}

#[cfg(feature = "peer-vqf")]
fn build_peer(name: &str, peer: &str) -> Result<DynFilter, EvalError> {
    crate::peers::build(peer).ok_or_else(|| unknown(name))
}

#[cfg(not(feature = "peer-vqf"))]
fn build_peer(name: &str, _peer: &str) -> Result<DynFilter, EvalError> {
    Err(unknown(name))
}

/// The filter `name` from the TOML configuration `text` (read from `path`, used in
/// messages): the keys of the variant's configuration type (`EskfConfig` for the `eskf*`
/// variants, `GyroFilterConfig`, `TriadFilterConfig`, `TriaidFilterConfig`,
/// `MadgwickConfig`, `MahonyConfig`), laid over the variant's defaults
/// ([`Variant::default_config`]). Unknown keys and out-of-range values are errors naming the
/// key (and its line where it can be found). The concrete [`AnyFilter`] can be copied, for
/// example to restore a state; [`build_filter_set`] boxes one with a [`Setup`].
pub fn any_filter_from_toml(
    name: &str,
    text: &str,
    path: &std::path::Path,
) -> Result<AnyFilter<f64>, EvalError> {
    any_filter_for(name, Sensor::Broad, Some((text, path)))
}

/// As [`any_filter_from_toml`], over the defaults set for `sensor`, from a table already
/// parsed or built in code (the Python bindings turn a dict into one). `origin` names the table's source in messages; errors name
/// the key but no line.
pub fn any_filter_from_table(
    name: &str,
    sensor: Sensor,
    user: toml::Table,
    origin: &std::path::Path,
) -> Result<AnyFilter<f64>, EvalError> {
    let variant = configurable_variant(name, origin)?;
    build(
        Setup::from(sensor).config(variant).overlay_table(user),
        origin,
    )
}

fn config_error(path: &std::path::Path, message: String) -> EvalError {
    EvalError::Config {
        path: path.to_path_buf(),
        message,
    }
}

fn configurable_variant(name: &str, path: &std::path::Path) -> Result<Variant, EvalError> {
    if name.starts_with("peer-") {
        return Err(config_error(
            path,
            format!("filter `{name}` takes no configuration"),
        ));
    }
    name.parse().map_err(|_| unknown(name))
}

/// The filter of an overlaid configuration (the layering is
/// [`VariantConfig::overlay_toml`]'s); errors name `path`.
fn build(
    config: Result<VariantConfig<f64>, OverlayError>,
    path: &std::path::Path,
) -> Result<AnyFilter<f64>, EvalError> {
    config
        .map_err(|e| config_error(path, e.0))?
        .build()
        .map_err(|e| config_error(path, e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;
    use triaid_filter::presets::MAG_DELAY;
    use triaid_filter::{Madgwick, MadgwickConfig};

    /// Same configuration and state. Compared through `Debug` (shortest round-trip floats),
    /// as a fresh filter's status holds a NaN time, which `PartialEq` never finds equal.
    fn assert_same(a: &AnyFilter<f64>, b: &AnyFilter<f64>, what: &str) {
        assert_eq!(format!("{a:?}"), format!("{b:?}"), "{what}");
    }

    #[test]
    fn configs_start_from_the_filter_crates_defaults() {
        // The defaults come from `Variant::default_config`, including the `triaid` variant's
        // BROAD-like magnetometer noise, and build the same filter as `Variant::build`.
        for v in Variant::ALL {
            let ours = v.default_config::<f64>().build().unwrap();
            assert_same(&ours, &v.build().unwrap(), v.name());
        }
        let VariantConfig::Triaid(c) = Variant::Triaid.default_config::<f64>() else {
            panic!("triaid has a TriaidFilterConfig");
        };
        assert_eq!(
            c.triaid.triad.mag_noise.noise_std,
            triaid_filter::presets::MAG_NOISE_STD
        );
    }

    #[test]
    fn variants_serialise_by_their_names() {
        for v in Variant::ALL {
            assert_eq!(
                serde_json::to_string(&v).unwrap(),
                format!("\"{}\"", v.name())
            );
            assert_eq!(
                serde_json::from_str::<Variant>(&format!("\"{v}\"")).unwrap(),
                v
            );
        }
    }

    #[test]
    fn recordings_played_backwards_negate_the_delays_under_the_overlay() {
        let eskf = |setup: Setup, overlay: Option<&str>| {
            let overlay = overlay.map(|t| (t, Path::new("b.toml")));
            let AnyFilter::Eskf(f) = any_filter_set("eskf", setup, overlay).unwrap() else {
                panic!("not an ESKF")
            };
            (f.config().gyro_delay, f.config().mag_delay)
        };
        let backwards = |sensor| Setup {
            sensor,
            backwards: true,
        };
        let broad = Sensor::Broad.gyro().delay;
        assert_eq!(eskf(backwards(Sensor::Broad), None), (-broad, -MAG_DELAY));
        let ah100b = Sensor::Ah100b.gyro().delay;
        assert!(ah100b > 0.0);
        assert_eq!(
            eskf(backwards(Sensor::Ah100b), None),
            (-ah100b, -Sensor::Ah100b.mag_delay())
        );
        // The overlay is laid over the reversed timing, and wins where it speaks.
        let text = "mag_delay = 0.002\n";
        assert_eq!(eskf(backwards(Sensor::Broad), Some(text)), (-broad, 0.002));
        // Forwards, `Setup::from(sensor)` is the sensor's.
        assert_eq!(eskf(Sensor::Broad.into(), None), (broad, MAG_DELAY));
        // The peers have no delays to tell and build the same.
        assert!(build_filter_set("gyro", backwards(Sensor::Broad), None).is_ok());
    }

    #[test]
    fn a_sensor_is_laid_under_the_overlay() {
        // The overlay wins over the sensor's figures; the sensor's stay where it is silent.
        let text = "gyro_rate_noise = 1e-4\n";
        let path = Path::new("s.toml");
        let AnyFilter::Eskf(f) =
            any_filter_for("eskf", Sensor::Ah100b, Some((text, path))).unwrap()
        else {
            panic!("not an ESKF")
        };
        assert_eq!(f.config().gyro_rate_noise, 1e-4);
        assert_eq!(f.config().initial_bias_std, Sensor::Ah100b.gyro().bias_std);
        // Without either, the default filter.
        let plain = any_filter_for("eskf", Sensor::Broad, None).unwrap();
        assert_same(&plain, &Variant::Eskf.build().unwrap(), "eskf");
        assert!(build_filter_for("madgwick", Sensor::Ah100b, None).is_ok());
        assert!(any_filter_for("no-such", Sensor::Broad, None).is_err());
    }

    #[test]
    fn an_empty_config_gives_the_default_filter() {
        for v in Variant::ALL {
            let from_toml = any_filter_from_toml(v.name(), "", Path::new("empty.toml")).unwrap();
            assert_same(&from_toml, &v.build().unwrap(), v.name());
        }
    }

    #[test]
    fn a_config_keeps_the_observations_a_variant_leaves_out() {
        // `eskf-gyro-triaid` has no gravity or heading observation; setting a key of the
        // TRIAID frames must not bring them back.
        let text = "[triaid]\nnoise_scale = 1.5\n";
        let AnyFilter::Eskf(f) =
            any_filter_from_toml("eskf-gyro-triaid", text, Path::new("e.toml")).unwrap()
        else {
            panic!("not an ESKF")
        };
        let c = f.config();
        assert!(c.gravity.is_none() && c.heading.is_none(), "{c:?}");
        assert_eq!(c.triaid.map(|t| t.noise_scale), Some(1.5));
        // A sub-table given for an observation the variant leaves out turns it on, over the
        // observation's own defaults.
        let text = "[gravity]\ntau = 2.0\n";
        let AnyFilter::Eskf(f) =
            any_filter_from_toml("eskf-gyro-triaid", text, Path::new("e.toml")).unwrap()
        else {
            panic!("not an ESKF")
        };
        assert_eq!(f.config().gravity.and_then(|g| g.tau), Some(2.0));
    }

    #[test]
    fn a_config_key_changes_only_that_setting() {
        let text = "beta = 0.05\n";
        let got = any_filter_from_toml("madgwick", text, Path::new("m.toml")).unwrap();
        let want = Madgwick::new(MadgwickConfig {
            beta: 0.05,
            ..MadgwickConfig::default()
        })
        .unwrap();
        assert_same(&got, &AnyFilter::Madgwick(want), "beta");
        let err = any_filter_from_toml("triaid", "x = 1\n", Path::new("t.toml")).unwrap_err();
        assert!(err.to_string().contains("t.toml: line 1"), "{err}");
    }

    #[test]
    fn a_table_overlays_like_its_toml_text() {
        let text = "beta = 0.05\n[init]\nuse_magnetometer = false\n";
        let table: toml::Table = toml::from_str(text).unwrap();
        let from_table =
            any_filter_from_table("madgwick", Sensor::Broad, table, Path::new("<dict>")).unwrap();
        let from_text = any_filter_from_toml("madgwick", text, Path::new("m.toml")).unwrap();
        assert_same(&from_table, &from_text, "table and text");
        // Errors name the key and the origin, but no line (a table has none).
        let mut bad = toml::Table::new();
        bad.insert("x".into(), toml::Value::Integer(1));
        let err =
            any_filter_from_table("triaid", Sensor::Broad, bad, Path::new("<dict>")).unwrap_err();
        let msg = err.to_string();
        assert!(msg.starts_with("<dict>: unknown field `x`"), "{msg}");
        let err = any_filter_from_table(
            "nope",
            Sensor::Broad,
            toml::Table::new(),
            Path::new("<dict>"),
        );
        assert!(matches!(err, Err(EvalError::UnknownFilter { .. })));
    }

    #[test]
    fn the_peers_of_the_build_follow_its_features() {
        // VQF's two with `peer-vqf` (or `peers`), the ahrs pair with `peers` only; each one
        // named builds, each one not built is an unknown filter.
        let names = filter_names();
        assert_eq!(names.contains(&"peer-vqf"), cfg!(feature = "peer-vqf"));
        assert_eq!(names.contains(&"peer-vqf-6d"), cfg!(feature = "peer-vqf"));
        assert_eq!(names.contains(&"peer-madgwick"), cfg!(feature = "peers"));
        for name in PEER_NAMES {
            let built = built_peer_names().contains(name);
            match build_filter(name) {
                Ok(_) => assert!(built, "{name} built without its feature"),
                Err(EvalError::UnknownFilter { .. }) => assert!(!built, "{name} not built"),
                Err(e) => panic!("{name}: {e}"),
            }
        }
    }
}
