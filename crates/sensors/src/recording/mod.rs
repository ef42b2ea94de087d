//! Recording CSV files (the format stated below, which is that of the BROAD files in
//! `shared/data/broad`, and the files of other loggers, by column name and with declared
//! units).
//!
//! A recording is a text table with one header line and one row per sample. The writer
//! writes, and the BROAD files hold:
//!
//! `t,gx,gy,gz,ax,ay,az,mx,my,mz[,qw,qx,qy,qz][,moving]`
//!
//! - `t`: time, s (`f64`);
//! - `gx..gz`: angular rate, rad/s, body frame;
//! - `ax..az`: specific force, m/s², body frame (points up at rest);
//! - `mx..mz`: magnetic field, body frame, µT (or the sensor's unitless scale);
//! - `qw..qz` (optional): truth `nav_from_body` (Hamilton, scalar first, nav = ENU), the literal
//!   `nan` in all four fields where the truth is missing;
//! - `moving` (optional): `1` if the sample lies in a scored movement phase, `0` otherwise.
//!
//! The reader ([`RecordingReader`]) takes more than that:
//! - columns found by name in any order, with the usual aliases (`time`, `gyr_x`, `acc_x`,
//!   `mag_x`, ...; see [`Columns`] for the list), case and separators ignored, unknown columns
//!   ignored and named in the [`ReadSummary`]; or given explicitly by a [`ColumnMap`];
//! - units per sensor ([`Units`]: deg/s, g, gauss, mG, nT, ms, ...), converted to s, rad/s,
//!   m/s² and µT as the values are read;
//! - 6-axis files (no magnetometer columns): `mag` is `None` on every row;
//! - blank or `nan` magnetometer cells: no fresh value on that row;
//! - a UTF-8 byte-order mark, CRLF line ends, quoted fields (a data row's cells one line each:
//!   a stray quote spoils its own row only), blank lines, `#` comment lines
//!   before the header, a tab or `;` delimiter when the header has no comma, `moving` written `0.0`/`1.0`/`true`/`false`;
//! - bad rows skipped and counted by reason ([`BadRowReason`], [`ReadSummary`]), or, with
//!   [`ReaderOptions::strict`], the first one an error naming its file, line, column and field.
//!
//! A file that is not a recording (empty, binary, or without a time, gyro or accelerometer
//! column) is a [`RecordingError::Header`] that says what is missing.
//!
//! Files may be gzip-compressed (detected from the magic bytes `1f 8b`, not the file name).
//! Reading is streaming: memory use does not grow with the file.
//!
//! ## Magnetometer freshness
//! [`ImuSample::mag`] is `Some` only for a *fresh* magnetometer value. Recordings carry a value
//! on every row, so the reader decides which rows are fresh; see [`MagFreshness`]. What the
//! BROAD files contain (checked on all 15 files in `shared/data/broad`): the magnetometer rows
//! follow a fixed pattern of three kinds, for example `F H H I F I F H H I F I ...`:
//! - `F`, fresh: a new value, about 101 Hz (5.6e4 rows at 285.714 Hz hold about 2.0e4 of them);
//! - `H`, held: the previous row's value repeated exactly;
//! - `I`, interpolated: a value that differs from its neighbours but is their exact midpoint
//!   (to the written precision of 1e-4 µT). In every file the number of `I` rows equals the
//!   number of `F` rows (±2), and the count of midpoint rows is the same for any tolerance from
//!   1e-4 to 1e-2 µT, so the classification does not hinge on the tolerance.
//!
//! So only about 35 % of the rows carry a measurement; the README's "new value on 5 of 7 rows"
//! counts the interpolated rows as new. The default, [`MagFreshness::ChangedNotInterpolated`],
//! keeps only the `F` rows. Detecting `I` needs the next row, which the reader looks ahead to
//! (one row of lookahead, still streaming).
//!
//! [`ImuSample::mag`]: triaid_measurement::ImuSample::mag

mod axes;
mod columns;
mod error;
mod freshness;
mod layout;
mod reader;
mod record;
mod row;
mod summary;
mod units;
mod writer;

pub use axes::SensorAxes;
pub use columns::{ColumnMap, Columns, Field};
pub use error::{Location, RecordingError};
pub use freshness::MagFreshness;
pub use layout::Layout;
pub use reader::{
    open_recording, open_recording_with, read_recording, read_recording_from,
    read_recording_from_with, read_recording_with, ReaderOptions, Recording, RecordingReader,
};
pub use record::{convert_record, Record};
pub use summary::{BadRowReason, ReadSummary, SkippedRows};
pub use units::{AccelUnit, GyroUnit, MagUnit, ParseSpecError, TimeUnit, Units, STANDARD_GRAVITY};
pub use writer::{create_recording, RecordingWriter};
