//! A filter from its name and a configuration given as a dict, as TOML text or as keyword
//! arguments, laid over the variant's defaults by triaid-eval (the same code as `triaid run
//! --config FILE.toml`).

use std::path::Path;

use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use triaid_eval::filters::{any_filter_for, any_filter_from_table};
use triaid_filter::{AnyFilter, Sensor, Variant, VARIANT_NAMES};

use crate::errors::{eval_error, value_error};

/// The sensor named `name` (`triaid.SENSORS`).
pub fn sensor(name: &str) -> PyResult<Sensor> {
    name.parse().map_err(|_| {
        value_error(format!(
            "unknown sensor `{name}` (known: {})",
            Sensor::NAMES.join(", ")
        ))
    })
}

/// Builds the filter `name`: its defaults set for `sensor`, then `config` (a dict or TOML
/// text), then the keys of `options` (keyword arguments) over both.
pub fn build(
    name: &str,
    sensor: Sensor,
    config: Option<&Bound<'_, PyAny>>,
    options: Option<&Bound<'_, PyDict>>,
) -> PyResult<AnyFilter<f64>> {
    let options = match options {
        Some(d) if !d.is_empty() => Some(table(d, "")?),
        _ => None,
    };
    let config = config.filter(|c| !c.is_none());
    let Some(config) = config else {
        return match options {
            Some(o) => from_table(name, sensor, o, "<options>"),
            None => defaults(name, sensor),
        };
    };
    if let Ok(text) = config.cast::<PyString>() {
        let text = text.to_cow()?;
        let text: &str = &text;
        return match options {
            None => any_filter_for(name, sensor, Some((text, Path::new("<config>"))))
                .map_err(eval_error),
            Some(o) => {
                let mut base: toml::Table = toml::from_str(text).map_err(|e| {
                    let msg: Vec<&str> = e.message().split_whitespace().collect();
                    value_error(format!("<config>: {}", msg.join(" ")))
                })?;
                merge(&mut base, o);
                from_table(name, sensor, base, "<config + options>")
            }
        };
    }
    if let Ok(d) = config.cast::<PyDict>() {
        let mut base = table(d, "")?;
        let origin = match options {
            Some(o) => {
                merge(&mut base, o);
                "<config + options>"
            }
            None => "<config>",
        };
        return from_table(name, sensor, base, origin);
    }
    Err(not_a_config(config))
}

/// A configuration given as a dict or as TOML text, as TOML text (for an overlay laid over
/// several filters' defaults, as `triaid eval --config FILE.toml` lays its file).
pub fn toml_text(config: &Bound<'_, PyAny>) -> PyResult<String> {
    if let Ok(text) = config.cast::<PyString>() {
        return Ok(text.to_cow()?.into_owned());
    }
    if let Ok(d) = config.cast::<PyDict>() {
        return toml::to_string(&table(d, "")?).map_err(|e| value_error(format!("config: {e}")));
    }
    Err(not_a_config(config))
}

/// The error for a `config` that is neither a dict nor TOML text.
fn not_a_config(config: &Bound<'_, PyAny>) -> PyErr {
    let got = config
        .get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_default();
    PyTypeError::new_err(format!("config: expected a dict or TOML text, got {got}"))
}

fn from_table(
    name: &str,
    sensor: Sensor,
    table: toml::Table,
    origin: &str,
) -> PyResult<AnyFilter<f64>> {
    any_filter_from_table(name, sensor, table, Path::new(origin)).map_err(eval_error)
}

/// The variant's defaults set for `sensor`, exactly as `triaid run --sensor` without
/// `--config` builds it.
fn defaults(name: &str, sensor: Sensor) -> PyResult<AnyFilter<f64>> {
    let variant: Variant = name.parse().map_err(|_| {
        value_error(format!(
            "unknown filter `{name}` (known: {})",
            VARIANT_NAMES.join(", ")
        ))
    })?;
    variant
        .default_config()
        .for_sensor(sensor)
        .build()
        .map_err(|e| value_error(format!("filter `{name}`: {e}")))
}

/// Lays `user` over `base`, table by table (as the eval crate does for a TOML file).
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

fn key_path(prefix: &str, key: &str) -> String {
    if prefix.is_empty() {
        key.to_string()
    } else {
        format!("{prefix}.{key}")
    }
}

/// A dict with string keys as a TOML table.
fn table(d: &Bound<'_, PyDict>, prefix: &str) -> PyResult<toml::Table> {
    let mut t = toml::Table::new();
    for (k, v) in d.iter() {
        let key: String = k.extract().map_err(|_| {
            value_error(format!(
                "config: keys must be strings, found {} in `{}`",
                k.repr().map(|r| r.to_string()).unwrap_or_default(),
                if prefix.is_empty() { "<top>" } else { prefix }
            ))
        })?;
        let path = key_path(prefix, &key);
        let value = value(&v, &path)?;
        t.insert(key, value);
    }
    Ok(t)
}

/// A Python value (bool, int, float, str, dict, list or tuple; numpy scalars too) as a TOML
/// value.
fn value(v: &Bound<'_, PyAny>, path: &str) -> PyResult<toml::Value> {
    if v.is_none() {
        return Err(value_error(format!(
            "config key `{path}`: None is not a value (a configuration has no null); leave \
             the key out to keep its default"
        )));
    }
    if v.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(v.extract()?));
    }
    if v.is_instance_of::<PyInt>() {
        let i: i64 = v.extract().map_err(|_| {
            value_error(format!(
                "config key `{path}`: integer out of the 64-bit range"
            ))
        })?;
        return Ok(toml::Value::Integer(i));
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(v.extract()?));
    }
    if let Ok(s) = v.cast::<PyString>() {
        return Ok(toml::Value::String(s.to_cow()?.into_owned()));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        return Ok(toml::Value::Table(table(d, path)?));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let mut items = Vec::new();
        for (i, item) in v.try_iter()?.enumerate() {
            items.push(value(&item?, &format!("{path}[{i}]"))?);
        }
        return Ok(toml::Value::Array(items));
    }
    // numpy scalars: integers have `__index__`, floats convert to `float`.
    if let Ok(i) = v.extract::<i64>() {
        return Ok(toml::Value::Integer(i));
    }
    if let Ok(x) = v.extract::<f64>() {
        return Ok(toml::Value::Float(x));
    }
    Err(value_error(format!(
        "config key `{path}`: cannot use a value of type {}",
        v.get_type().name()?
    )))
}
