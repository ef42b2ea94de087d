//! Filters by name: every variant of `triaid-filter` ([`VARIANT_NAMES`]) and, with the
//! `peers` feature, the peer filters (`peer-vqf`, `peer-madgwick`, `peer-mahony`).

use triaid_filter::{AnyFilter, FilterError, VARIANT_NAMES};

use crate::evaluate::DynFilter;
use crate::EvalError;

/// Names of the peer filters (available with the `peers` feature).
pub const PEER_NAMES: &[&str] = &["peer-vqf", "peer-madgwick", "peer-mahony"];

/// Every filter name this build knows: the variants, then the peers if enabled.
pub fn filter_names() -> Vec<&'static str> {
    let mut v: Vec<&'static str> = VARIANT_NAMES.to_vec();
    if cfg!(feature = "peers") {
        v.extend_from_slice(PEER_NAMES);
    }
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
    if let Some(peer) = name.strip_prefix("peer-") {
        return build_peer(name, peer);
    }
    if !VARIANT_NAMES.contains(&name) {
        return Err(unknown(name));
    }
    let f = AnyFilter::<f64>::from_name(name).map_err(|e| filter_error(name, e))?;
    Ok(Box::new(f))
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

#[cfg(feature = "peers")]
fn build_peer(name: &str, peer: &str) -> Result<DynFilter, EvalError> {
    crate::peers::build(peer).ok_or_else(|| unknown(name))
}

#[cfg(not(feature = "peers"))]
fn build_peer(name: &str, _peer: &str) -> Result<DynFilter, EvalError> {
    Err(unknown(name))
}

/// Builds the filter `name` from the TOML configuration `text` (read from `path`, used in
/// messages): the keys of the variant's configuration type (`EskfConfig` for the `eskf*`
/// variants, `GyroFilterConfig`, `TriadFilterConfig`, `TriaidFilterConfig`,
/// `MadgwickConfig`, `MahonyConfig`), laid over the variant's defaults. Unknown keys and
/// out-of-range values are errors naming the key (and its line where it can be found).
pub fn build_filter_from_toml(
    name: &str,
    text: &str,
    path: &std::path::Path,
) -> Result<DynFilter, EvalError> {
    use triaid_filter::{
        Eskf, GyroFilter, GyroFilterConfig, Madgwick, MadgwickConfig, Mahony, MahonyConfig,
        TriadFilter, TriadFilterConfig, TriaidFilter, TriaidFilterConfig, Variant,
    };
    let cfg_err = |message: String| EvalError::Config {
        path: path.to_path_buf(),
        message,
    };
    if name.starts_with("peer-") {
        return Err(cfg_err(format!("filter `{name}` takes no configuration")));
    }
    let variant: Variant = name.parse().map_err(|_| unknown(name))?;
    let user: toml::Table = toml::from_str(text).map_err(|e| cfg_err(one_line(&e.to_string())))?;
    let built = |e: FilterError| cfg_err(e.to_string());
    let f: AnyFilter<f64> = match variant {
        Variant::Gyro => AnyFilter::Gyro(
            GyroFilter::new(overlay(GyroFilterConfig::default(), user, text, &cfg_err)?)
                .map_err(built)?,
        ),
        Variant::Triad => AnyFilter::Triad(
            TriadFilter::new(overlay(TriadFilterConfig::default(), user, text, &cfg_err)?)
                .map_err(built)?,
        ),
        Variant::Triaid => {
            // As `Variant::build`: the BROAD-like magnetometer noise.
            let mut d = TriaidFilterConfig::default();
            d.triaid.triad.mag_noise = triaid_measurement::VectorNoise::white(0.7);
            AnyFilter::Triaid(TriaidFilter::new(overlay(d, user, text, &cfg_err)?).map_err(built)?)
        }
        Variant::Madgwick => AnyFilter::Madgwick(
            Madgwick::new(overlay(MadgwickConfig::default(), user, text, &cfg_err)?)
                .map_err(built)?,
        ),
        Variant::Mahony => AnyFilter::Mahony(
            Mahony::new(overlay(MahonyConfig::default(), user, text, &cfg_err)?).map_err(built)?,
        ),
        v => {
            let d = v
                .eskf_config::<f64>()
                .ok_or_else(|| cfg_err(format!("no configuration for `{name}`")))?;
            AnyFilter::Eskf(Eskf::new(overlay(d, user, text, &cfg_err)?).map_err(built)?)
        }
    };
    Ok(Box::new(f))
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Lays the user's table over the serialised defaults and deserialises the result.
fn overlay<C>(
    defaults: C,
    user: toml::Table,
    text: &str,
    cfg_err: &dyn Fn(String) -> EvalError,
) -> Result<C, EvalError>
where
    C: serde::Serialize + serde::de::DeserializeOwned,
{
    let mut base = match toml::Value::try_from(&defaults) {
        Ok(toml::Value::Table(t)) => t,
        _ => toml::Table::new(),
    };
    merge(&mut base, user);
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
        cfg_err(format!("{line}{msg}"))
    })
}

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
