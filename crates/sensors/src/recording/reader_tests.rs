//! Unit tests of the recording reader (`reader.rs`): NaN truth and flags, malformed lines
//! with their location, bad rows counted or strict, BOM/CRLF/quotes, not-a-recording errors,
//! 6-axis files with units and blank magnetometer cells, blank gyro cells, truncated gzip.
use std::io::Write;

use nalgebra::Vector3;

use super::*;

fn read_str(s: &str) -> Vec<Result<Record<f64>, RecordingError>> {
    RecordingReader::<_, f64>::new(s.as_bytes(), None).collect()
}

fn read_strict(s: &str) -> Vec<Result<Record<f64>, RecordingError>> {
    let options = ReaderOptions {
        strict: true,
        ..Default::default()
    };
    RecordingReader::<_, f64>::with_options(s.as_bytes(), None, options).collect()
}

const HEAD: &str = "t,gx,gy,gz,ax,ay,az,mx,my,mz,qw,qx,qy,qz,moving\n";

#[test]
fn nan_truth_and_moving() {
    let s =
        format!("{HEAD}0,1,2,3,4,5,6,7,8,9,nan,nan,nan,nan,0\n0.1,1,2,3,4,5,6,7,8,9,0,0,0,2,1\n");
    let r: Vec<_> = read_str(&s).into_iter().map(Result::unwrap).collect();
    assert_eq!(r.len(), 2);
    assert!(r[0].truth.is_none());
    assert_eq!(r[0].moving, Some(false));
    assert_eq!(r[0].line, 2);
    let q = r[1].truth.unwrap();
    assert!((q.k - 1.0).abs() < 1e-15);
    assert_eq!(r[1].moving, Some(true));
}

#[test]
fn malformed_lines_name_line_and_column() {
    let cases = [
        ("", "line 0"),
        ("x,y\n", "bad header"),
        (
            &format!("{HEAD}0,1,2,3,4,5,6,7,8,9,1,0,0,0\n") as &str,
            "expected 15 fields, found 14",
        ),
        (
            &format!("{HEAD}0,1,2,3,4,5,6,7,8,9,1,0,0,0,0\n0,1,2,zz,4,5,6,7,8,9,1,0,0,0,0\n"),
            "line 3, column 4 (gz): not a number",
        ),
        (
            &format!("{HEAD}0,1,2,3,4,5,6,7,8,9,1,nan,0,0,0\n"),
            "column 12 (qx)",
        ),
        (
            &format!("{HEAD}0,1,2,3,4,5,6,7,8,9,1,0,0,0,2\n"),
            "column 15 (moving)",
        ),
        (
            &format!("{HEAD}0,1,2,3,4,inf,6,7,8,9,1,0,0,0,0\n"),
            "column 6 (ay): must be finite",
        ),
        (
            &format!("{HEAD}0,1,2,3,4,5,6,7,8,9,0,0,0,0,0\n"),
            "zero length",
        ),
    ];
    for (text, want) in cases {
        let all = read_strict(text);
        let err = all
            .into_iter()
            .find_map(Result::err)
            .unwrap_or_else(|| panic!("no error for {text:?}"));
        let msg = err.to_string();
        assert!(msg.contains(want), "{msg:?} lacks {want:?}");
    }
}

#[test]
fn a_bad_row_is_skipped_and_counted_or_ends_a_strict_read() {
    let s = format!("{HEAD}0,1,2,3,4,5,6,7,8,9,1,0,0,0,0\nbad\n0.2,1,2,3,4,5,6,7,8,9,1,0,0,0,0\n");
    let mut reader = RecordingReader::<_, f64>::new(s.as_bytes(), None);
    let all: Vec<_> = reader.by_ref().collect();
    assert_eq!(all.len(), 2);
    assert!(all.iter().all(Result::is_ok));
    assert_eq!(all[1].as_ref().unwrap().line, 4);
    let summary = reader.summary();
    assert_eq!(summary.records, 2);
    assert_eq!(summary.skipped_for(BadRowReason::FieldCount), 1);
    assert_eq!(summary.skipped[0].first_line, 3);
    // Strict: the row before, then the error, then nothing.
    let all = read_strict(&s);
    assert_eq!(all.len(), 2);
    assert!(all[0].is_ok());
    let e = all[1].as_ref().unwrap_err().to_string();
    assert!(
        e.contains("line 3") && e.contains("expected 15 fields, found 1"),
        "{e}"
    );
}

#[test]
fn bom_crlf_quotes_comments_and_blank_lines() {
    let s = "\u{feff}# logger v2\r\n\"time\",\"gx\",gy,gz,ax,ay,az,moving\r\n\
             0,1,2,3,4,5,6,0.0\r\n\r\n  \r\n0.1,1,\"2\",3,4,5,6,true\r\n\
             0.2,1,2,3,4,5,6,1.0\r\n";
    let mut reader = RecordingReader::<_, f64>::new(s.as_bytes(), None);
    let r: Vec<Record<f64>> = reader.by_ref().map(Result::unwrap).collect();
    assert_eq!(r.iter().map(|r| r.line).collect::<Vec<_>>(), [3, 6, 7]);
    assert_eq!(
        r.iter().map(|r| r.moving).collect::<Vec<_>>(),
        [Some(false), Some(true), Some(true)]
    );
    assert!(r.iter().all(|r| r.sample.mag.is_none()));
    assert_eq!(r[1].sample.gyro.unwrap().y, 2.0);
    assert_eq!(reader.summary().skipped_rows(), 0);
    // Tab-separated, and a strict error on a CRLF file names the right line.
    let s = "t\tgx\tgy\tgz\tax\tay\taz\r\n0\t1\t2\t3\t4\t5\t6\r\n1\t1\t2\tx\t4\t5\t6\r\n";
    let all = read_strict(s);
    assert!(all[0].is_ok());
    let e = all[1].as_ref().unwrap_err().to_string();
    assert!(e.contains("line 3, column 4 (gz): not a number"), "{e}");
}

#[test]
fn not_a_recording_says_what_is_missing() {
    let header_error = |bytes: &[u8]| -> String {
        let r: Result<Vec<Record<f64>>, _> = read_recording_from(bytes, Some(Path::new("x.csv")));
        match r {
            Err(e @ RecordingError::Header { .. }) => e.to_string(),
            other => panic!("{other:?}"),
        }
    };
    let e = header_error(&[0x54, 0x4d, 0x0f, 0x01, 0x31, 0x00, 0x00, 0x10, b'\n']);
    assert!(
        e.starts_with("x.csv: line 1: bad header: not a recording: binary data"),
        "{e}"
    );
    let e = header_error(b"\xff\xfe,\xfa\n1,2\n");
    assert!(
        e.contains("binary data, not a text table (not UTF-8)"),
        "{e}"
    );
    let e = header_error(b"0.1,0.2,0.3\n");
    assert!(e.contains("holds numbers, not column names"), "{e}");
    let e = header_error(b"# only a comment\n\n");
    assert!(e.contains("no header line"), "{e}");
    let e = header_error(&vec![b'a'; 70_000]);
    assert!(e.contains("no line break in the first 64 KiB"), "{e}");
    // Inconsistent columns are another error (a folder scan does not skip them).
    let r: Result<Vec<Record<f64>>, _> =
        read_recording_from(&b"t,gx,gy,gz,ax,ay,az,mx\n"[..], None);
    assert!(matches!(r, Err(RecordingError::Columns { .. })), "{r:?}");
}

#[test]
fn six_axis_files_units_and_blank_magnetometer_cells() {
    // 7 columns: no magnetometer on any row.
    let s = "t,gx,gy,gz,ax,ay,az\n0,1,2,3,4,5,6\n0.01,1,2,3,4,5,6\n";
    let mut reader = RecordingReader::<_, f64>::new(s.as_bytes(), None);
    assert!(!reader.columns().unwrap().has_mag());
    assert!(reader.all(|r| r.unwrap().sample.mag.is_none()));
    // Units are converted; blank or nan magnetometer cells are no fresh value; an
    // unknown column is ignored and named.
    let s = "time_ms,gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z,mag_x,mag_y,mag_z,temp\n\
             0,180,0,-90,1,0,0,0.5,0,0,20\n\
             10,180,0,-90,1,0,0,,,,20\n\
             20,180,0,-90,1,0,0,nan,NaN,nan,20\n\
             30,180,0,-90,1,0,0,0.25,0,0,20\n";
    let options = ReaderOptions {
        units: "gyro=deg/s,accel=g,mag=gauss".parse().unwrap(),
        ..Default::default()
    };
    let mut reader = RecordingReader::<_, f64>::with_options(s.as_bytes(), None, options);
    let r: Vec<Record<f64>> = reader.by_ref().map(Result::unwrap).collect();
    assert_eq!(r[1].sample.t, 0.01, "time_ms carries its unit");
    assert_eq!(r[0].sample.gyro.unwrap().x, std::f64::consts::PI);
    assert_eq!(r[0].sample.gyro.unwrap().z, -std::f64::consts::FRAC_PI_2);
    assert_eq!(r[0].sample.accel.x, 9.80665);
    let fresh: Vec<Option<f64>> = r.iter().map(|r| r.sample.mag.map(|m| m.x)).collect();
    assert_eq!(fresh, [Some(50.0), None, None, Some(25.0)]);
    assert_eq!(reader.summary().ignored_columns, ["temp"]);
    assert_eq!(reader.summary().skipped_rows(), 0);
}

#[test]
fn truncated_gzip_is_an_error_not_a_panic() {
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    let mut text = String::from(HEAD);
    for i in 0..2000 {
        text.push_str(&format!("{i},1,2,3,4,5,6,7,8,9,1,0,0,0,0\n"));
    }
    gz.write_all(text.as_bytes()).unwrap();
    let bytes = gz.finish().unwrap();
    let whole: Vec<Record<f64>> = read_recording_from(&bytes[..], None).unwrap();
    assert_eq!(whole.len(), 2000);
    for cut in [1, 5, 20, bytes.len() / 2, bytes.len() - 3] {
        let r: Result<Vec<Record<f64>>, _> =
            read_recording_from(&bytes[..cut], Some(Path::new("cut.csv.gz")));
        let e = r.expect_err("truncated gzip must fail");
        assert!(e.to_string().contains("cut.csv.gz"), "{e}");
    }
}

/// Three blank or `nan` gyro cells: a record without a gyro value (the rest of the row as
/// written), counted in the summary and not a bad row, in strict mode too; one or two: a bad
/// row, skipped and counted, or the end of a strict read naming the first blank cell.
#[test]
fn blank_or_nan_gyro_rows_have_no_gyro_value_and_partly_blank_ones_are_bad() {
    let s = format!(
        "{HEAD}0,1,2,3,4,5,6,7,8,9,1,0,0,0,0\n0.1,,,,4,5,6,7,8,9,1,0,0,0,0\n\
         0.2,nan,NaN, nan ,4,5,6,7.5,8,9,1,0,0,0,1\n0.3,1,,3,4,5,6,7,8,9,1,0,0,0,0\n\
         0.4,nan,nan,3,4,5,6,7,8,9,1,0,0,0,0\n0.5,1,2,3,4,5,6,7,8,9,1,0,0,0,0\n"
    );
    let mut reader = RecordingReader::<_, f64>::new(s.as_bytes(), None);
    let r: Vec<Record<f64>> = reader.by_ref().map(Result::unwrap).collect();
    assert_eq!(r.iter().map(|x| x.line).collect::<Vec<_>>(), [2, 3, 4, 7]);
    assert_eq!(r[0].sample.gyro, Some(Vector3::new(1.0, 2.0, 3.0)));
    assert_eq!(r[1].sample.gyro, None);
    assert_eq!(r[2].sample.gyro, None);
    assert_eq!(r[2].sample.accel, Vector3::new(4.0, 5.0, 6.0));
    assert_eq!(r[2].sample.mag, Some(Vector3::new(7.5, 8.0, 9.0)));
    assert_eq!(r[2].moving, Some(true));
    let summary = reader.summary();
    assert_eq!(
        (summary.gyro_missing, summary.gyro_missing_from),
        (2, Some(3))
    );
    assert_eq!(summary.skipped_for(BadRowReason::GyroPartlyMissing), 2);
    assert_eq!(summary.skipped[0].first_line, 5);
    assert_eq!(
        summary.line().unwrap(),
        "skipped 2 of 6 rows (gyro-partly-missing 2 from line 5); \
         2 rows without a gyro value (from line 3)"
    );
    let all = read_strict(&s);
    assert_eq!(all.len(), 4);
    assert!(all[..3].iter().all(Result::is_ok));
    let e = all[3].as_ref().unwrap_err().to_string();
    assert!(e.contains("line 5, column 3 (gy): missing"), "{e}");
}

#[test]
fn a_stray_quote_spoils_its_own_row_only() {
    // Read as CSV, the quote would open a field that runs to the end of the file, and the
    // rows after it would be lost in one skipped row.
    let s = format!(
        "{HEAD}0,1,2,3,4,5,6,7,8,9,1,0,0,0,0\n0.1,1,\"2,3,4,5,6,7,8,9,1,0,0,0,0\n\
         0.2,1,2,3,4,5,6,7,8,9,1,0,0,0,0\n0.3,1,\"2\",3,4,5,6,7,8,9,1,0,0,0,0\n"
    );
    let mut reader = RecordingReader::<_, f64>::new(s.as_bytes(), None);
    let r: Vec<Record<f64>> = reader.by_ref().map(Result::unwrap).collect();
    assert_eq!(r.iter().map(|r| r.line).collect::<Vec<_>>(), [2, 4, 5]);
    assert_eq!(r[2].sample.gyro.unwrap().y, 2.0);
    assert_eq!(reader.summary().skipped_rows(), 1);
    let e = read_strict(&s)[1].as_ref().unwrap_err().to_string();
    assert!(e.contains("line 3"), "{e}");
}
