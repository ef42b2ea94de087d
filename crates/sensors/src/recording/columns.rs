//! Which column of a recording holds what: the fields a row can carry ([`Field`]), the names
//! they are known by (aliases), an explicit map from fields to column names ([`ColumnMap`]),
//! and the columns resolved from a header line ([`Columns`]).
//!
//! A header name is matched after normalising it: letters lower-cased, surrounding spaces and
//! the separators `_`, `-`, `.` and spaces removed, so `Gyro_X`, `gyro-x` and `gyrox` are one
//! name. The aliases, per axis `x`, `y`, `z` (`w` for the scalar part of the truth):
//!
//! | field | names |
//! |---|---|
//! | time | `t`, `time`, `timestamp`, `time_s`, `t_s`, `timestamp_s`; with its unit: `t_ms`, `time_ms`, `timestamp_ms`, `.._us`, `.._ns` |
//! | gyro | `gx`, `g_x`, `gyro_x`, `gyr_x`, `gyroscope_x`, `wx`, `w_x`, `omega_x`, `angular_velocity_x` |
//! | accelerometer | `ax`, `a_x`, `acc_x`, `accel_x`, `accelerometer_x`, `acceleration_x` |
//! | magnetometer | `mx`, `m_x`, `mag_x`, `magn_x`, `magnetometer_x`, `magnetic_field_x` |
//! | truth | `qw`, `q_w`, `quat_w`, `quaternion_w` (and `x`, `y`, `z`) |
//! | movement flag | `moving`, `movement`, `is_moving` |

use std::collections::BTreeMap;
use std::fmt;
use std::str::FromStr;

use super::units::{ParseSpecError, TimeUnit};

/// A field of a recording row.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Field {
    /// Time.
    T,
    /// Angular rate about body x.
    Gx,
    /// Angular rate about body y.
    Gy,
    /// Angular rate about body z.
    Gz,
    /// Specific force along body x.
    Ax,
    /// Specific force along body y.
    Ay,
    /// Specific force along body z.
    Az,
    /// Magnetic field along body x.
    Mx,
    /// Magnetic field along body y.
    My,
    /// Magnetic field along body z.
    Mz,
    /// Truth quaternion, scalar part.
    Qw,
    /// Truth quaternion, x.
    Qx,
    /// Truth quaternion, y.
    Qy,
    /// Truth quaternion, z.
    Qz,
    /// The movement flag.
    Moving,
}

/// Number of [`Field`]s.
pub(super) const FIELDS: usize = 15;

impl Field {
    /// Every field, in the order of the canonical header.
    pub const ALL: [Field; FIELDS] = [
        Field::T,
        Field::Gx,
        Field::Gy,
        Field::Gz,
        Field::Ax,
        Field::Ay,
        Field::Az,
        Field::Mx,
        Field::My,
        Field::Mz,
        Field::Qw,
        Field::Qx,
        Field::Qy,
        Field::Qz,
        Field::Moving,
    ];

    /// The canonical name (`t`, `gx`, ..., `moving`), as in the header the writer writes.
    pub fn name(self) -> &'static str {
        const NAMES: [&str; FIELDS] = [
            "t", "gx", "gy", "gz", "ax", "ay", "az", "mx", "my", "mz", "qw", "qx", "qy", "qz",
            "moving",
        ];
        NAMES[self as usize]
    }

    /// The field of a canonical name (any case), if it is one.
    pub fn from_name(name: &str) -> Option<Field> {
        let name = name.trim();
        Field::ALL
            .into_iter()
            .find(|f| f.name().eq_ignore_ascii_case(name))
    }

    pub(super) fn index(self) -> usize {
        self as usize
    }
}

impl fmt::Display for Field {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A header name normalised for matching: lower case, without `_`, `-`, `.`, spaces.
fn normalise(name: &str) -> String {
    name.trim()
        .chars()
        .filter(|c| !matches!(c, '_' | '-' | '.' | ' ' | '\t'))
        .flat_map(char::to_lowercase)
        .collect()
}

/// The field (and, for time, the unit its name carries) that a normalised name is an alias of.
fn alias(normalised: &str) -> Option<(Field, Option<TimeUnit>)> {
    const TIME: [&str; 6] = ["t", "time", "timestamp", "times", "ts", "timestamps"];
    const TIME_UNITS: [(&str, TimeUnit); 3] = [
        ("ms", TimeUnit::Milliseconds),
        ("us", TimeUnit::Microseconds),
        ("ns", TimeUnit::Nanoseconds),
    ];
    const GYRO: [&str; 8] = [
        "g",
        "gyro",
        "gyr",
        "gyroscope",
        "w",
        "omega",
        "angularvelocity",
        "angvel",
    ];
    const ACCEL: [&str; 6] = ["a", "acc", "accel", "accelerometer", "acceleration", "accl"];
    const MAG: [&str; 6] = [
        "m",
        "mag",
        "magn",
        "magnetometer",
        "magneticfield",
        "magfield",
    ];
    const QUAT: [&str; 3] = ["q", "quat", "quaternion"];
    const MOVING: [&str; 3] = ["moving", "movement", "ismoving"];

    let n = normalised;
    if TIME.contains(&n) {
        return Some((Field::T, None));
    }
    for (suffix, unit) in TIME_UNITS {
        if let Some(stem) = n.strip_suffix(suffix) {
            if ["t", "time", "timestamp"].contains(&stem) {
                return Some((Field::T, Some(unit)));
            }
        }
    }
    if MOVING.contains(&n) {
        return Some((Field::Moving, None));
    }
    let (stem, axis) = n.split_at(n.char_indices().last()?.0);
    let pick = |fields: [Field; 3]| match axis {
        "x" => Some(fields[0]),
        "y" => Some(fields[1]),
        "z" => Some(fields[2]),
        _ => None,
    };
    let field = if GYRO.contains(&stem) {
        pick([Field::Gx, Field::Gy, Field::Gz])
    } else if ACCEL.contains(&stem) {
        pick([Field::Ax, Field::Ay, Field::Az])
    } else if MAG.contains(&stem) {
        pick([Field::Mx, Field::My, Field::Mz])
    } else if QUAT.contains(&stem) {
        match axis {
            "w" => Some(Field::Qw),
            _ => pick([Field::Qx, Field::Qy, Field::Qz]),
        }
    } else {
        None
    };
    field.map(|f| (f, None))
}

/// An explicit map from fields to the names of the columns that hold them, for files whose
/// names the aliases do not cover (or cover wrongly). Fields not in the map are found by
/// their aliases; a column named in the map is not matched by alias.
///
/// As text (`FromStr`, `Display`; the CLI's `--columns`): comma-separated `FIELD=COLUMN`
/// pairs with the canonical field names (`t`, `gx`..`gz`, `ax`..`az`, `mx`..`mz`,
/// `qw`..`qz`, `moving`). Column names are matched case-insensitively, first as written,
/// then normalised as the aliases are. Serialised as a map from field name to column name.
///
/// ```
/// use triaid_sensors::recording::{ColumnMap, Field};
/// let map: ColumnMap = "t=Time (s),gx=rate_roll".parse().unwrap();
/// assert_eq!(map.get(Field::T), Some("Time (s)"));
/// assert_eq!(map.get(Field::Gy), None);
/// ```
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(
    try_from = "BTreeMap<String, String>",
    into = "BTreeMap<String, String>"
)]
pub struct ColumnMap {
    names: [Option<String>; FIELDS],
}

impl ColumnMap {
    /// An empty map (every field by its aliases).
    pub fn new() -> Self {
        Self::default()
    }

    /// Says that `field` is in the column named `column`.
    pub fn set(&mut self, field: Field, column: impl Into<String>) -> &mut Self {
        self.names[field.index()] = Some(column.into());
        self
    }

    /// [`Self::set`], by value.
    pub fn with(mut self, field: Field, column: impl Into<String>) -> Self {
        self.set(field, column);
        self
    }

    /// The column given for `field`, if any.
    pub fn get(&self, field: Field) -> Option<&str> {
        self.names[field.index()].as_deref()
    }

    /// Whether no field is given.
    pub fn is_empty(&self) -> bool {
        self.names.iter().all(Option::is_none)
    }
}

impl fmt::Display for ColumnMap {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut first = true;
        for field in Field::ALL {
            if let Some(c) = self.get(field) {
                if !first {
                    f.write_str(",")?;
                }
                write!(f, "{field}={c}")?;
                first = false;
            }
        }
        Ok(())
    }
}

impl FromStr for ColumnMap {
    type Err = ParseSpecError;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let mut map = ColumnMap::new();
        for pair in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let Some((key, column)) = pair.split_once('=') else {
                return Err(ParseSpecError(format!(
                    "`{pair}`: expected FIELD=COLUMN (e.g. gx=gyr_x)"
                )));
            };
            map.insert(key, column.trim())?;
        }
        Ok(map)
    }
}

impl ColumnMap {
    fn insert(&mut self, key: &str, column: &str) -> Result<(), ParseSpecError> {
        let field = Field::from_name(key).ok_or_else(|| {
            ParseSpecError(format!(
                "unknown field `{}` (known: t, gx, gy, gz, ax, ay, az, mx, my, mz, qw, qx, qy, \
                 qz, moving)",
                key.trim()
            ))
        })?;
        if column.is_empty() {
            return Err(ParseSpecError(format!("{field}: empty column name")));
        }
        if self.get(field).is_some() {
            return Err(ParseSpecError(format!("{field} given twice")));
        }
        self.set(field, column);
        Ok(())
    }
}

impl TryFrom<BTreeMap<String, String>> for ColumnMap {
    type Error = ParseSpecError;

    fn try_from(m: BTreeMap<String, String>) -> Result<Self, Self::Error> {
        let mut map = ColumnMap::new();
        for (k, v) in &m {
            map.insert(k, v)?;
        }
        Ok(map)
    }
}

impl From<ColumnMap> for BTreeMap<String, String> {
    fn from(m: ColumnMap) -> Self {
        Field::ALL
            .into_iter()
            .filter_map(|f| m.get(f).map(|c| (f.name().to_string(), c.to_string())))
            .collect()
    }
}

/// The columns of one recording, resolved from its header: where each field is, and which
/// columns were not used.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Columns {
    names: Vec<String>,
    index: [Option<usize>; FIELDS],
    time_unit: Option<TimeUnit>,
}

/// Why a header did not resolve: not a recording at all (no time, gyro or accelerometer
/// columns), or a recording whose columns are inconsistent.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(super) enum ResolveError {
    NotARecording(String),
    Inconsistent(String),
}

impl Columns {
    /// Number of fields in the header (every row must have as many).
    pub fn count(&self) -> usize {
        self.names.len()
    }

    /// The 0-based column of `field`, if the file has it.
    pub fn index(&self, field: Field) -> Option<usize> {
        self.index[field.index()]
    }

    /// The header's name of column `column` (0-based), trimmed.
    pub fn name(&self, column: usize) -> Option<&str> {
        self.names.get(column).map(String::as_str)
    }

    /// Whether the file has the three magnetometer columns (else it is a 6-axis recording:
    /// `mag` is `None` on every row).
    pub fn has_mag(&self) -> bool {
        self.index(Field::Mx).is_some()
    }

    /// Whether the file has the four truth columns.
    pub fn has_truth(&self) -> bool {
        self.index(Field::Qw).is_some()
    }

    /// Whether the file has the movement flag.
    pub fn has_moving(&self) -> bool {
        self.index(Field::Moving).is_some()
    }

    /// The time unit the time column's name carries (`time_ms`: milliseconds), if any.
    pub fn time_unit_from_name(&self) -> Option<TimeUnit> {
        self.time_unit
    }

    /// The names of the columns that hold no field (ignored), in header order.
    pub fn ignored(&self) -> impl Iterator<Item = &str> + '_ {
        self.names
            .iter()
            .enumerate()
            .filter(|(i, _)| !self.index.contains(&Some(*i)))
            .map(|(_, n)| n.as_str())
    }

    /// Resolves the header `names` (one per column) with the explicit `map`.
    pub(super) fn resolve(names: Vec<String>, map: &ColumnMap) -> Result<Self, ResolveError> {
        let normalised: Vec<String> = names.iter().map(|n| normalise(n)).collect();
        let mut index: [Option<usize>; FIELDS] = [None; FIELDS];
        let mut claimed = vec![false; names.len()];
        let shown = |i: usize| format!("column {} (`{}`)", i + 1, names[i]);
        // Explicit names first: as written (any case), else normalised.
        for field in Field::ALL {
            let Some(want) = map.get(field) else { continue };
            let exact: Vec<usize> = (0..names.len())
                .filter(|&i| names[i].eq_ignore_ascii_case(want.trim()))
                .collect();
            let found = if exact.is_empty() {
                let w = normalise(want);
                (0..names.len()).filter(|&i| normalised[i] == w).collect()
            } else {
                exact
            };
            match found.as_slice() {
                [i] => {
                    if claimed[*i] {
                        return Err(ResolveError::Inconsistent(format!(
                            "{} is given for two fields",
                            shown(*i)
                        )));
                    }
                    claimed[*i] = true;
                    index[field.index()] = Some(*i);
                }
                [] => {
                    return Err(ResolveError::Inconsistent(format!(
                        "no column `{want}` (given for {field}); the header has: {}",
                        list(&names)
                    )))
                }
                [a, b, ..] => {
                    return Err(ResolveError::Inconsistent(format!(
                        "`{want}` (given for {field}) matches {} and {}",
                        shown(*a),
                        shown(*b)
                    )))
                }
            }
        }
        // Then the aliases, for the fields not given.
        let mut time_unit = None;
        for i in 0..names.len() {
            if claimed[i] {
                continue;
            }
            let Some((field, unit)) = alias(&normalised[i]) else {
                continue;
            };
            if map.get(field).is_some() {
                continue;
            }
            if let Some(j) = index[field.index()] {
                return Err(ResolveError::Inconsistent(format!(
                    "{} and {} are both {field}; name the one to use explicitly \
                     (a column map, `--columns {field}=NAME`)",
                    shown(j),
                    shown(i)
                )));
            }
            index[field.index()] = Some(i);
            claimed[i] = true;
            if field == Field::T {
                time_unit = unit;
            }
        }
        let columns = Columns {
            names,
            index,
            time_unit,
        };
        columns.check()?;
        Ok(columns)
    }

    /// Required fields present, sensor groups complete.
    fn check(&self) -> Result<(), ResolveError> {
        let has = |f: Field| self.index(f).is_some();
        let group = |fs: &[Field]| fs.iter().filter(|f| has(**f)).count();
        let gyro = [Field::Gx, Field::Gy, Field::Gz];
        let accel = [Field::Ax, Field::Ay, Field::Az];
        let mut missing = Vec::new();
        if !has(Field::T) {
            missing.push("no time column (t, time, timestamp, time_s, time_ms, ...)");
        }
        if group(&gyro) == 0 {
            missing.push("no gyro columns (gx, gyro_x, gyr_x, wx, omega_x, ...)");
        }
        if group(&accel) == 0 {
            missing.push("no accelerometer columns (ax, acc_x, accel_x, ...)");
        }
        if !missing.is_empty() {
            let numbers = self.names.iter().all(|n| n.trim().parse::<f64>().is_ok());
            let what = if numbers {
                "the first line holds numbers, not column names: a recording starts with a \
                 header line such as `t,gx,gy,gz,ax,ay,az,mx,my,mz`"
                    .to_string()
            } else {
                format!(
                    "{}; the header has: {}",
                    missing.join(", "),
                    list(&self.names)
                )
            };
            return Err(ResolveError::NotARecording(format!(
                "not a recording: {what}"
            )));
        }
        let groups: [(&str, &[Field]); 4] = [
            ("gyro", &gyro),
            ("accelerometer", &accel),
            ("magnetometer", &[Field::Mx, Field::My, Field::Mz]),
            ("truth", &[Field::Qw, Field::Qx, Field::Qy, Field::Qz]),
        ];
        for (what, fields) in groups {
            let n = group(fields);
            if n > 0 && n < fields.len() {
                let names = |present: bool| -> String {
                    fields
                        .iter()
                        .filter(|f| has(**f) == present)
                        .map(|f| f.name())
                        .collect::<Vec<_>>()
                        .join(", ")
                };
                return Err(ResolveError::Inconsistent(format!(
                    "{what} columns incomplete: found {}, missing {}",
                    names(true),
                    names(false)
                )));
            }
        }
        Ok(())
    }
}

/// `a, b, c` (at most 20 names, each cut to 40 characters).
fn list(names: &[String]) -> String {
    let mut shown: Vec<String> = names
        .iter()
        .take(20)
        .map(|n| format!("`{}`", n.chars().take(40).collect::<String>()))
        .collect();
    if names.len() > 20 {
        shown.push(format!("... ({} columns)", names.len()));
    }
    shown.join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn resolve(header: &str, map: &str) -> Result<Columns, ResolveError> {
        Columns::resolve(
            header.split(',').map(|s| s.trim().to_string()).collect(),
            &map.parse().unwrap(),
        )
    }

    #[test]
    fn aliases_in_any_order_and_case() {
        let c = resolve(
            "Timestamp, ACC_X,acc_y,acc_z, gyr_x,gyr_y,gyr_z, temp, Magn-X,magn_y,magn_z, Movement",
            "",
        )
        .unwrap();
        assert_eq!(c.index(Field::T), Some(0));
        assert_eq!(c.index(Field::Ax), Some(1));
        assert_eq!(c.index(Field::Gz), Some(6));
        assert_eq!(c.index(Field::Mx), Some(8));
        assert_eq!(c.index(Field::Moving), Some(11));
        assert!(c.has_mag() && c.has_moving() && !c.has_truth());
        assert_eq!(c.ignored().collect::<Vec<_>>(), ["temp"]);
        assert_eq!(c.count(), 12);
        // Every listed spelling of every field.
        for (name, field) in [
            ("time_s", Field::T),
            ("wx", Field::Gx),
            ("omega_y", Field::Gy),
            ("gyro_z", Field::Gz),
            ("accel_x", Field::Ax),
            ("mag_y", Field::My),
            ("quat_w", Field::Qw),
            ("q_z", Field::Qz),
            ("is_moving", Field::Moving),
        ] {
            assert_eq!(alias(&normalise(name)).map(|a| a.0), Some(field), "{name}");
        }
        assert_eq!(
            alias(&normalise("timestamp_ms")),
            Some((Field::T, Some(TimeUnit::Milliseconds)))
        );
        assert_eq!(alias(&normalise("temperature")), None);
        assert_eq!(alias(&normalise("x")), None);
    }

    #[test]
    fn six_axis_and_explicit_names() {
        let c = resolve("t,gx,gy,gz,ax,ay,az", "").unwrap();
        assert!(!c.has_mag());
        // An explicit name wins over the aliases, and its column is not matched again.
        let c = resolve("time,wz,wy,wx,ax,ay,az", "gx=wz,gz=wx").unwrap();
        assert_eq!(c.index(Field::Gx), Some(1));
        assert_eq!(c.index(Field::Gz), Some(3));
        assert_eq!(c.index(Field::Gy), Some(2));
        let c = resolve(
            "Zeit,Drehrate X,Drehrate Y,Drehrate Z,ax,ay,az",
            "t=zeit,gx=Drehrate X,gy=drehrate_y,gz=DREHRATE Z",
        )
        .unwrap();
        assert_eq!(c.index(Field::Gy), Some(2));
    }

    #[test]
    fn what_is_missing_or_inconsistent_is_named() {
        let msg = |r: Result<Columns, ResolveError>| match r {
            Err(ResolveError::NotARecording(m)) => format!("not: {m}"),
            Err(ResolveError::Inconsistent(m)) => format!("bad: {m}"),
            Ok(_) => "ok".into(),
        };
        let cases = [
            ("t,qw,qx,qy,qz", "", "not: not a recording: no gyro columns"),
            ("name,kind", "", "no time column"),
            ("0.1,2,3", "", "holds numbers"),
            (
                "t,gx,gy,gz,ax,ay,az,mx,my",
                "",
                "bad: magnetometer columns incomplete: found mx, my, missing mz",
            ),
            ("t,gx,gy,ax,ay,az", "", "gyro columns incomplete"),
            (
                "t,gx,gy,gz,gyro_x,ax,ay,az",
                "",
                "column 2 (`gx`) and column 5 (`gyro_x`) are both gx",
            ),
            (
                "t,gx,gy,gz,ax,ay,az",
                "mx=compass",
                "no column `compass` (given for mx)",
            ),
        ];
        for (header, map, want) in cases {
            let m = msg(resolve(header, map));
            assert!(m.contains(want), "{header}: {m:?} lacks {want:?}");
        }
    }

    #[test]
    fn column_map_text_and_serde() {
        let m: ColumnMap = "t=time, gx=gyr_x,moving=flag".parse().unwrap();
        assert_eq!(m.to_string(), "t=time,gx=gyr_x,moving=flag");
        let b: BTreeMap<String, String> = m.clone().into();
        assert_eq!(ColumnMap::try_from(b).unwrap(), m);
        for (bad, says) in [
            ("speed=v", "unknown field `speed`"),
            ("gx", "expected FIELD=COLUMN"),
            ("gx=a,gx=b", "gx given twice"),
            ("gx=", "empty column name"),
        ] {
            let e = bad.parse::<ColumnMap>().unwrap_err().to_string();
            assert!(e.contains(says), "{e}");
        }
    }
}
