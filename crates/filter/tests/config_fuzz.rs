//! A configuration a user writes may set any setting to any value: every variant's defaults
//! with one or two settings (numbers, flags, whole blocks switched off) replaced at random by
//! odd values (zero, negative, tiny, huge) is either refused when it is laid over the defaults
//! or built, or (in `f64`) it runs a simulated minute without panicking and without NaN: each sample is
//! refused with the estimate unchanged or taken with a finite unit attitude, a finite
//! covariance with a positive diagonal and a finite gyro bias.

mod sim;

use proptest::prelude::*;
use sim::{Sensors, Sim};
use triaid_filter::measurement::Real;
use triaid_filter::{AnyFilter, AttitudeFilter, Variant, VariantConfig};

/// Every leaf of a configuration table (a number or a flag) and every table (a block that
/// may be switched off), by its key path.
fn paths(table: &toml::Table, prefix: &mut Vec<String>, out: &mut Vec<(Vec<String>, Kind)>) {
    for (k, v) in table {
        prefix.push(k.clone());
        match v {
            toml::Value::Integer(_) | toml::Value::Float(_) => {
                out.push((prefix.clone(), Kind::Number))
            }
            toml::Value::Boolean(_) => out.push((prefix.clone(), Kind::Flag)),
            toml::Value::Table(t) => {
                out.push((prefix.clone(), Kind::Block));
                paths(t, prefix, out);
            }
            _ => {}
        }
        prefix.pop();
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    Number,
    Flag,
    Block,
}

/// The value a setting of `kind` is given (`pick` chooses among the odd ones).
fn odd(kind: Kind, pick: usize, current: Option<&toml::Value>) -> toml::Value {
    const NUMBERS: [f64; 12] = [
        0.0, -1.0, -1e-9, 1e-300, 1e-9, 1e-3, 0.5, 2.0, 1e3, 1e9, 1e300, -1e300,
    ];
    match kind {
        Kind::Number => match current {
            // An integer setting (a count) stays an integer.
            Some(toml::Value::Integer(_)) => {
                toml::Value::Integer([0, 1, 2, 1_000_000, -1, i64::MAX][pick % 6])
            }
            _ => toml::Value::Float(NUMBERS[pick % NUMBERS.len()]),
        },
        Kind::Flag => toml::Value::Boolean(!matches!(current, Some(toml::Value::Boolean(true)))),
        Kind::Block => toml::Value::Boolean(false),
    }
}

fn lookup<'a>(table: &'a toml::Table, path: &[String]) -> Option<&'a toml::Value> {
    let (last, head) = path.split_last()?;
    let mut t = table;
    for k in head {
        t = t.get(k)?.as_table()?;
    }
    t.get(last)
}

/// A table holding only `value` at `path`.
fn overlay_of(path: &[String], value: toml::Value) -> toml::Table {
    let mut v = value;
    for k in path.iter().rev() {
        let mut t = toml::Table::new();
        t.insert(k.clone(), v);
        v = toml::Value::Table(t);
    }
    match v {
        toml::Value::Table(t) => t,
        _ => unreachable!("the path is not empty"),
    }
}

fn defaults_table(v: Variant) -> toml::Table {
    let config = v.default_config::<f64>();
    let value = match config {
        VariantConfig::Gyro(c) => toml::Value::try_from(c),
        VariantConfig::Triad(c) => toml::Value::try_from(c),
        VariantConfig::Triaid(c) => toml::Value::try_from(c),
        VariantConfig::Madgwick(c) => toml::Value::try_from(c),
        VariantConfig::Mahony(c) => toml::Value::try_from(c),
        VariantConfig::Eskf(c) => toml::Value::try_from(c),
    };
    match value {
        Ok(toml::Value::Table(t)) => t,
        other => panic!("{v}: defaults not a table: {other:?}"),
    }
}

fn run<T: Real>(v: Variant, f: &mut AnyFilter<T>, seed: u64) -> Result<(), TestCaseError> {
    let mut sim = Sim::new(Sensors::default(), seed);
    let cast =
        |s: &triaid_filter::measurement::ImuSample<f64>| triaid_filter::measurement::ImuSample {
            t: s.t,
            gyro: s.gyro.map(|w| w.cast::<T>()),
            accel: s.accel.cast::<T>(),
            mag: s.mag.map(|m| m.cast::<T>()),
        };
    for k in 0..6000 {
        let s = if k == 0 {
            sim.first().sample
        } else {
            sim.advance().sample
        };
        let before = (f.nav_from_body(), f.attitude_covariance(), f.gyro_bias());
        if f.update(&cast(&s)).is_err() {
            let after = (f.nav_from_body(), f.attitude_covariance(), f.gyro_bias());
            prop_assert!(
                after == before,
                "{v}: a refused sample changed the estimate at {k}"
            );
        }
        sim::check_estimate(f, v, k).map_err(TestCaseError::fail)?;
    }
    Ok(())
}

/// The seed of this file's cases.
const SEED: u64 = 26002;

proptest! {
    #![proptest_config(sim::seeded(SEED, 1000))]

    /// In `f64`. (In `f32` the covariance form runs out of digits before odd settings do:
    /// `eskf-gyro-triaid` with `anchor_heading_std` of 0.3 rad or more, six times its
    /// default, keeps the attitude's heading variance near 0.1 rad² and the bias's near
    /// 1e-8 for minutes, and the frame updates then take the covariance apart; up to 0.2 rad
    /// it holds. The defaults are tested in `f32` by `fuzz.rs` and `robustness.rs`.)
    #[test]
    fn odd_settings_are_refused_or_run_without_nan(
        variant in 0..Variant::ALL.len(),
        picks in prop::collection::vec((any::<prop::sample::Index>(), 0..64usize), 1..3),
        seed in 0..100u64,
    ) {
        let v = Variant::ALL[variant];
        let defaults = defaults_table(v);
        let mut leaves = Vec::new();
        paths(&defaults, &mut Vec::new(), &mut leaves);
        prop_assume!(!leaves.is_empty());
        // Each setting laid over the last (as two files would be).
        let mut config = v.default_config::<f64>();
        let mut text = String::new();
        for (index, pick) in &picks {
            let (path, kind) = index.get(&leaves);
            let one = overlay_of(path, odd(*kind, *pick, lookup(&defaults, path)));
            text += &toml::to_string(&one).expect("a table");
            let Ok(c) = config.overlay_table(one) else {
                // Refused, with its reason: fine.
                return Ok(());
            };
            config = c;
        }
        if let Ok(mut f) = config.build() {
            run::<f64>(v, &mut f, seed).map_err(|e| TestCaseError::fail(format!("{e}\n{text}")))?;
        }
    }
}
