//! The AH100B serial protocol ("Skylark"/"TM" frames, research/sensors.md §1.3).
//!
//! A frame is 57 bytes, multi-byte fields little-endian:
//!
//! | bytes | field |
//! |---|---|
//! | 0..2 | `'T' 'M'` (0x54 0x4D) |
//! | 2 | class 0x0F |
//! | 3 | id 0x01 |
//! | 4..6 | payload length, u16 = 49 |
//! | 6 | flags (reserved; over-range and run-mode bits) |
//! | 7..55 | 12 × f32: roll, pitch, yaw (deg); gyro x, y, z (deg/s); accel x, y, z (g); mag x, y, z (unitless) |
//! | 55..57 | CRC-16/ARC of bytes 2..55 (class, id, length, payload), u16 |
//!
//! All vectors are in the *module* frame (z down: level and still, accel z reads −1 g and,
//! in the northern hemisphere, mag z is positive). [`Ah100bFrame::to_sample`] maps them to the
//! project's body frame through an explicit rotation `body_from_module` (default π about x,
//! see [`crate::params::Ah100b`]) and to SI units: deg → rad, deg/s → rad/s,
//! g → m/s² with standard gravity 9.80665 (the vendor's ROS driver uses 9.8; the standard
//! value is the definition of the unit g). The magnetometer stays in module units.
//!
//! The decoder ([`FrameDecoder`]) is incremental: feed it any chunks of bytes; it never
//! panics, resynchronises after garbage by scanning for `'T' 'M'`, and on any rejection drops a
//! single byte before scanning again, so a good frame that follows (or overlaps) a bad one is
//! never lost.

use std::io::{self, Read};
use std::path::Path;

use nalgebra::{UnitQuaternion, Vector3};
use triaid_measurement::{frames, EulerZyx, ImuSample, Real};

use crate::params::STANDARD_GRAVITY;

/// Frame length, bytes.
pub const FRAME_LEN: usize = 57;
/// Payload length of output mode 1 (Euler angles plus sensors), bytes.
pub const PAYLOAD_LEN: usize = 49;
/// Sync bytes `'T' 'M'`.
pub const SYNC: [u8; 2] = [0x54, 0x4D];
/// Frame class byte.
pub const CLASS: u8 = 0x0F;
/// Frame id byte.
pub const ID: u8 = 0x01;
/// Serial line speed, baud (8 data bits, no parity, 1 stop bit).
pub const BAUD: u32 = 115_200;

/// CRC-16/ARC (reflected polynomial 0xA001, initial value 0, no final XOR), computed bitwise.
/// Check value: `crc16_arc(b"123456789") == 0xBB3D`.
pub fn crc16_arc(data: &[u8]) -> u16 {
    let mut crc: u16 = 0;
    for &b in data {
        crc ^= u16::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xA001
            } else {
                crc >> 1
            };
        }
    }
    crc
}

/// One AH100B output frame, as sent (module frame, module units, `f32`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Ah100bFrame {
    /// Flags byte (reserved; over-range and run-mode bits).
    pub flags: u8,
    /// Roll, pitch, yaw of the module's own filter, deg (yaw 0 = north, ±180).
    pub euler_deg: [f32; 3],
    /// Angular rate, deg/s, module frame (bias removed by the module).
    pub gyro_dps: [f32; 3],
    /// Specific force, g, module frame (z ≈ −1 when level and still).
    pub accel_g: [f32; 3],
    /// Magnetic field, module frame, unitless (about 200 for the Earth's field).
    pub mag: [f32; 3],
}

impl Ah100bFrame {
    /// The 57 bytes of this frame.
    pub fn encode(&self) -> [u8; FRAME_LEN] {
        let mut b = [0u8; FRAME_LEN];
        b[0..2].copy_from_slice(&SYNC);
        b[2] = CLASS;
        b[3] = ID;
        b[4..6].copy_from_slice(&(PAYLOAD_LEN as u16).to_le_bytes());
        b[6] = self.flags;
        let vals = self
            .euler_deg
            .iter()
            .chain(&self.gyro_dps)
            .chain(&self.accel_g)
            .chain(&self.mag);
        for (i, v) in vals.enumerate() {
            b[7 + 4 * i..11 + 4 * i].copy_from_slice(&v.to_le_bytes());
        }
        let crc = crc16_arc(&b[2..55]);
        b[55..57].copy_from_slice(&crc.to_le_bytes());
        b
    }

    /// Parses a complete, already checked frame body (bytes 6..55: flags and 12 floats).
    fn from_payload(p: &[u8]) -> Self {
        let f = |i: usize| {
            let s = 1 + 4 * i;
            f32::from_le_bytes([p[s], p[s + 1], p[s + 2], p[s + 3]])
        };
        Self {
            flags: p[0],
            euler_deg: [f(0), f(1), f(2)],
            gyro_dps: [f(3), f(4), f(5)],
            accel_g: [f(6), f(7), f(8)],
            mag: [f(9), f(10), f(11)],
        }
    }

    /// Bit-exact equality (distinguishes -0.0 and NaN payloads).
    pub fn bits_eq(&self, other: &Self) -> bool {
        self.encode() == other.encode()
    }

    /// Converts to a sample in the project's body frame and SI units (see the module doc).
    /// `mag_fresh` says whether the magnetometer is a fresh value (the frame cannot tell).
    pub fn to_sample<T: Real>(
        &self,
        t: f64,
        body_from_module: &UnitQuaternion<f64>,
        mag_fresh: bool,
    ) -> ImuSample<T> {
        let v = |a: [f32; 3], k: f64| {
            let m = Vector3::new(f64::from(a[0]), f64::from(a[1]), f64::from(a[2])) * k;
            body_from_module.transform_vector(&m).map(T::lit)
        };
        ImuSample {
            t,
            gyro: Some(v(self.gyro_dps, std::f64::consts::PI / 180.0)),
            accel: v(self.accel_g, STANDARD_GRAVITY),
            mag: mag_fresh.then(|| v(self.mag, 1.0)),
        }
    }

    /// The module's attitude output as `nav_from_body` (nav = ENU with y = north, body =
    /// `body_from_module` applied to the module frame): the Euler angles are the aerospace
    /// ZYX angles of `ned_from_module`.
    pub fn nav_from_body(&self, body_from_module: &UnitQuaternion<f64>) -> UnitQuaternion<f64> {
        let d = |x: f32| f64::from(x).to_radians();
        let ned_from_module = EulerZyx {
            roll: d(self.euler_deg[0]),
            pitch: d(self.euler_deg[1]),
            yaw: d(self.euler_deg[2]),
        }
        .to_rotation();
        frames::enu_from_body(&ned_from_module) * body_from_module.inverse()
    }

    /// Builds the frame the module would send for a body-frame sample (SI units) and an
    /// attitude `nav_from_body`: the inverse of [`Self::to_sample`] and [`Self::nav_from_body`]
    /// (up to `f32` rounding). `mag` is in module units (the caller applies the module's
    /// scale).
    pub fn from_body<T: Real>(
        gyro: &Vector3<T>,
        accel: &Vector3<T>,
        mag: &Vector3<f64>,
        nav_from_body: &UnitQuaternion<f64>,
        body_from_module: &UnitQuaternion<f64>,
    ) -> Self {
        let to_module = |v: Vector3<f64>, k: f64| {
            let m = body_from_module.inverse_transform_vector(&v) * k;
            [m.x as f32, m.y as f32, m.z as f32]
        };
        let f64v = |v: &Vector3<T>| v.map(|x| x.to_f64());
        let ned_from_module = frames::ned_from_body(&(nav_from_body * body_from_module));
        let e = EulerZyx::from_rotation(&ned_from_module);
        Self {
            flags: 0,
            euler_deg: [
                e.roll.to_degrees() as f32,
                e.pitch.to_degrees() as f32,
                e.yaw.to_degrees() as f32,
            ],
            gyro_dps: to_module(f64v(gyro), 180.0 / std::f64::consts::PI),
            accel_g: to_module(f64v(accel), 1.0 / STANDARD_GRAVITY),
            mag: to_module(*mag, 1.0),
        }
    }
}

/// What the decoder has seen. Every input byte ends up either in an accepted frame or in a
/// rejected run: `bytes = 57 * frames + rejected_bytes + buffered`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DecoderStats {
    /// Bytes fed.
    pub bytes: u64,
    /// Frames accepted.
    pub frames: u64,
    /// Bytes discarded.
    pub rejected_bytes: u64,
    /// Runs of consecutive discarded bytes (garbage between frames, or a bad frame).
    pub rejected_runs: u64,
    /// Candidate frames (sync and valid header) whose CRC did not match.
    pub bad_crc: u64,
    /// Candidates with sync but a wrong class, id or length field.
    pub bad_header: u64,
}

/// Incremental frame decoder.
#[derive(Debug, Clone, Default)]
pub struct FrameDecoder {
    buf: Vec<u8>,
    /// Read position in `buf` (bytes before it are consumed).
    pos: usize,
    stats: DecoderStats,
    /// True while the last consumed byte was discarded (a rejected run is open).
    in_run: bool,
}

impl FrameDecoder {
    /// A new decoder.
    pub fn new() -> Self {
        Self::default()
    }

    /// The statistics so far.
    pub fn stats(&self) -> &DecoderStats {
        &self.stats
    }

    /// Bytes held waiting for the rest of a frame.
    pub fn buffered(&self) -> usize {
        self.buf.len() - self.pos
    }

    /// Adds bytes.
    pub fn feed(&mut self, bytes: &[u8]) {
        if self.pos > 0 && self.pos >= self.buf.len() / 2 {
            self.buf.drain(..self.pos);
            self.pos = 0;
        }
        self.buf.extend_from_slice(bytes);
        self.stats.bytes += bytes.len() as u64;
    }

    /// Adds bytes and appends every complete frame to `out`.
    pub fn feed_into(&mut self, bytes: &[u8], out: &mut Vec<Ah100bFrame>) {
        self.feed(bytes);
        while let Some(f) = self.next_frame() {
            out.push(f);
        }
    }

    /// Ends the stream: the buffered bytes of an incomplete frame are counted as rejected.
    pub fn finish(&mut self) {
        let n = self.buffered();
        if n > 0 {
            self.reject(n);
        }
    }

    fn reject(&mut self, n: usize) {
        if !self.in_run {
            self.stats.rejected_runs += 1;
            self.in_run = true;
        }
        self.stats.rejected_bytes += n as u64;
        self.pos += n;
    }

    /// The next complete frame in the buffered bytes, if any.
    pub fn next_frame(&mut self) -> Option<Ah100bFrame> {
        loop {
            let avail = &self.buf[self.pos..];
            // Scan for the first sync byte.
            match avail.iter().position(|&b| b == SYNC[0]) {
                None => {
                    let n = avail.len();
                    if n > 0 {
                        self.reject(n);
                    }
                    return None;
                }
                Some(0) => {}
                Some(i) => {
                    self.reject(i);
                    continue;
                }
            }
            let avail = &self.buf[self.pos..];
            if avail.len() < 2 {
                return None;
            }
            if avail[1] != SYNC[1] {
                self.reject(1);
                continue;
            }
            if avail.len() < 6 {
                return None;
            }
            let len = u16::from_le_bytes([avail[4], avail[5]]) as usize;
            if avail[2] != CLASS || avail[3] != ID || len != PAYLOAD_LEN {
                self.stats.bad_header += 1;
                self.reject(1);
                continue;
            }
            if avail.len() < FRAME_LEN {
                return None;
            }
            let crc = u16::from_le_bytes([avail[55], avail[56]]);
            if crc16_arc(&avail[2..55]) != crc {
                self.stats.bad_crc += 1;
                self.reject(1);
                continue;
            }
            let frame = Ah100bFrame::from_payload(&avail[6..55]);
            self.pos += FRAME_LEN;
            self.stats.frames += 1;
            self.in_run = false;
            return Some(frame);
        }
    }
}

/// Frames from any byte source (a captured file, a serial port): an iterator of
/// `io::Result<Ah100bFrame>`. Read timeouts (`ErrorKind::TimedOut`, `WouldBlock`) and
/// interruptions are retried; the end of the input ends the iteration.
pub struct FrameReader<R> {
    input: R,
    decoder: FrameDecoder,
    chunk: Box<[u8]>,
    eof: bool,
}

impl<R: Read> FrameReader<R> {
    /// A reader over `input`.
    pub fn new(input: R) -> Self {
        Self {
            input,
            decoder: FrameDecoder::new(),
            chunk: vec![0u8; 4096].into_boxed_slice(),
            eof: false,
        }
    }

    /// The decoder's statistics.
    pub fn stats(&self) -> &DecoderStats {
        self.decoder.stats()
    }
}

impl<R: Read> Iterator for FrameReader<R> {
    type Item = io::Result<Ah100bFrame>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(f) = self.decoder.next_frame() {
                return Some(Ok(f));
            }
            if self.eof {
                self.decoder.finish();
                return None;
            }
            match self.input.read(&mut self.chunk) {
                Ok(0) => self.eof = true,
                Ok(n) => self.decoder.feed(&self.chunk[..n]),
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::Interrupted
                            | io::ErrorKind::TimedOut
                            | io::ErrorKind::WouldBlock
                    ) => {}
                Err(e) => {
                    self.eof = true;
                    return Some(Err(e));
                }
            }
        }
    }
}

/// Opens a captured byte file (raw serial capture) as a frame iterator.
pub fn open_capture(path: &Path) -> io::Result<FrameReader<std::fs::File>> {
    Ok(FrameReader::new(std::fs::File::open(path)?))
}

/// Opens a serial port at 115200 8N1 (feature `serial`), e.g. `/dev/ttyUSB0` or `COM3`, with
/// a 100 ms read timeout (timeouts are retried by the reader).
#[cfg(feature = "serial")]
pub fn open_serial(
    port: &str,
) -> Result<FrameReader<Box<dyn serialport::SerialPort>>, serialport::Error> {
    open_serial_port(port, std::time::Duration::from_millis(100)).map(FrameReader::new)
}

/// Opens a serial port at 115200 8N1, no flow control (feature `serial`), exclusively, with
/// the given read timeout: a read returns `ErrorKind::TimedOut` after it without data, and
/// `BrokenPipe` (or another error) once the device is gone.
#[cfg(feature = "serial")]
pub fn open_serial_port(
    port: &str,
    timeout: std::time::Duration,
) -> Result<Box<dyn serialport::SerialPort>, serialport::Error> {
    serialport::new(port, BAUD)
        .data_bits(serialport::DataBits::Eight)
        .parity(serialport::Parity::None)
        .stop_bits(serialport::StopBits::One)
        .flow_control(serialport::FlowControl::None)
        .timeout(timeout)
        .open()
}

/// Turns frames into samples: time stamps `t0 + k / rate_hz`, mapping through
/// `body_from_module`, and magnetometer freshness by change (a value equal to the previous
/// frame's is a held value, `mag = None`).
#[derive(Debug, Clone)]
pub struct FrameToSample {
    /// Time of the first frame, s.
    pub t0: f64,
    /// Output rate, Hz.
    pub rate_hz: f64,
    /// Mounting rotation, module to body.
    pub body_from_module: UnitQuaternion<f64>,
    count: u64,
    last_mag: Option<[u32; 3]>,
}

impl FrameToSample {
    /// A converter at `rate_hz` with the default mounting (π about x).
    pub fn new(rate_hz: f64) -> Self {
        Self {
            t0: 0.0,
            rate_hz,
            body_from_module: crate::params::Ah100b::default().body_from_module,
            count: 0,
            last_mag: None,
        }
    }

    /// Counts `n` frames as lost (sent but not received, e.g. rejected for a bad CRC): the next
    /// frame's time stamp is `n` periods later than it would be.
    pub fn skip(&mut self, n: u64) {
        self.count += n;
    }

    /// Frames a rejected run of `bytes` bytes most likely held: a corrupted frame is rejected
    /// as one run of 57 bytes (the decoder resynchronises on the next frame's sync), garbage
    /// between frames (a few bytes) holds none. Rounded to the nearest whole frame.
    pub fn frames_in_run(bytes: u64) -> u64 {
        (bytes + FRAME_LEN as u64 / 2) / FRAME_LEN as u64
    }

    /// The sample of the next frame.
    pub fn convert<T: Real>(&mut self, f: &Ah100bFrame) -> ImuSample<T> {
        let t = self.t0 + self.count as f64 / self.rate_hz;
        self.count += 1;
        let bits = f.mag.map(f32::to_bits);
        let fresh = self.last_mag != Some(bits);
        self.last_mag = Some(bits);
        f.to_sample(t, &self.body_from_module, fresh)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc_check_value() {
        assert_eq!(crc16_arc(b"123456789"), 0xBB3D);
        assert_eq!(crc16_arc(b""), 0);
    }

    fn example() -> Ah100bFrame {
        // research/sensors.md §1.3 byte-sheet example.
        Ah100bFrame {
            flags: 0,
            euler_deg: [0.40, -0.22, -177.15],
            gyro_dps: [0.03, 0.03, 0.35],
            accel_g: [-0.019, 0.009, -0.993],
            mag: [-168.5, 5.2, 102.8],
        }
    }

    #[test]
    fn byte_sheet_example_decodes_to_its_values() {
        let bytes = example().encode();
        assert_eq!(&bytes[..6], &[0x54, 0x4D, 0x0F, 0x01, 0x31, 0x00]);
        let mut d = FrameDecoder::new();
        let mut out = Vec::new();
        d.feed_into(&bytes, &mut out);
        assert_eq!(out.len(), 1);
        let f = out[0];
        assert!(f.bits_eq(&example()));
        let m = f.mag.map(f64::from);
        let norm = (m[0] * m[0] + m[1] * m[1] + m[2] * m[2]).sqrt();
        assert!((norm - 197.4).abs() < 0.1, "{norm}");
        // Level and still in z-down: accel z about -1 g maps to +g on body z.
        let s: ImuSample<f64> = f.to_sample(
            0.0,
            &crate::params::Ah100b::default().body_from_module,
            true,
        );
        assert!((s.accel.z - 0.993 * STANDARD_GRAVITY).abs() < 1e-5);
        assert!((s.gyro.unwrap().z + 0.35f64.to_radians()).abs() < 1e-8);
        // Heading -177 deg: the module's x (forward) points nearly south in ENU.
        let q = f.nav_from_body(&crate::params::Ah100b::default().body_from_module);
        let fwd = q * Vector3::x();
        assert!(fwd.y < -0.99, "{fwd}");
    }

    #[test]
    fn round_trip_values_and_bytes() {
        let f = example();
        let b = f.encode();
        let mut d = FrameDecoder::new();
        d.feed(&b);
        let g = d.next_frame().unwrap();
        assert!(g.bits_eq(&f));
        assert_eq!(g.encode(), b);
        // Body -> frame -> body is exact to f32 rounding.
        let mounting = crate::params::Ah100b::default().body_from_module;
        let q = UnitQuaternion::from_euler_angles(0.1, -0.2, 2.0);
        let gyro = Vector3::new(0.1, -0.2, 0.3);
        let accel = Vector3::new(0.5, 1.0, 9.7);
        let mag = Vector3::new(100.0, -20.0, 150.0);
        let fr = Ah100bFrame::from_body(&gyro, &accel, &mag, &q, &mounting);
        let s: ImuSample<f64> = fr.to_sample(0.0, &mounting, true);
        assert!((s.gyro.unwrap() - gyro).norm() < 1e-6);
        assert!((s.accel - accel).norm() < 1e-5);
        assert!((s.mag.unwrap() - mag).norm() < 1e-4);
        assert!(fr.nav_from_body(&mounting).angle_to(&q) < 1e-5);
    }

    #[test]
    fn garbage_and_bad_frames_are_counted() {
        let good = example().encode();
        let mut bad = good;
        bad[20] ^= 0x01;
        let mut badlen = good;
        badlen[4] = 0x30;
        let mut stream = vec![0x00, 0x54, 0x54, 0x11];
        stream.extend_from_slice(&good);
        stream.extend_from_slice(&bad);
        stream.extend_from_slice(&good);
        stream.extend_from_slice(&badlen);
        stream.extend_from_slice(&good);
        stream.extend_from_slice(&good[..30]);
        let mut d = FrameDecoder::new();
        let mut out = Vec::new();
        // Feed one byte at a time: the incremental path.
        for b in &stream {
            d.feed_into(std::slice::from_ref(b), &mut out);
        }
        assert_eq!(out.len(), 3);
        let s = *d.stats();
        assert_eq!(s.frames, 3);
        assert_eq!(s.bad_crc, 1);
        assert_eq!(s.bad_header, 1);
        assert_eq!(s.rejected_runs, 3);
        assert_eq!(s.bytes, stream.len() as u64);
        assert_eq!(
            s.bytes,
            57 * s.frames + s.rejected_bytes + d.buffered() as u64
        );
    }

    #[test]
    fn lost_frames_keep_the_time_stamps_of_the_frames_after_them() {
        assert_eq!(FrameToSample::frames_in_run(0), 0);
        assert_eq!(FrameToSample::frames_in_run(5), 0);
        assert_eq!(FrameToSample::frames_in_run(57), 1);
        assert_eq!(FrameToSample::frames_in_run(57 + 20), 1);
        assert_eq!(FrameToSample::frames_in_run(114), 2);
        let mut c = FrameToSample::new(100.0);
        let f = example();
        assert_eq!(c.convert::<f64>(&f).t, 0.0);
        c.skip(2);
        assert!((c.convert::<f64>(&f).t - 0.03).abs() < 1e-12);
    }
}
