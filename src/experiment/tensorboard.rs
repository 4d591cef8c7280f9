//! TensorBoard event files, written by hand: a TFRecord stream of `Event` protocol buffers,
//! each carrying scalar summaries (`tag`, `simple_value`) at an env step. Only what a scalar
//! log needs: the file-version event, then one event per (step, scalars) record.
//!
//! TFRecord framing: `u64 length (LE) | u32 masked CRC-32C of the length bytes | data |
//! u32 masked CRC-32C of the data`, masked as `rotate_right(crc, 15) + 0xa282ead8`.
//! Event (tensorflow/core/util/event.proto): 1 `double wall_time`, 2 `int64 step`,
//! 3 `string file_version`, 5 `Summary summary`; Summary: 1 `repeated Value value`;
//! Summary.Value: 1 `string tag`, 2 `float simple_value`.

use std::io::Write;

/// CRC-32C (Castagnoli, reflected polynomial 0x82F63B78), the checksum of TFRecord framing.
pub fn crc32c(data: &[u8]) -> u32 {
    const TABLE: [u32; 256] = {
        let mut t = [0u32; 256];
        let mut i = 0;
        while i < 256 {
            let mut c = i as u32;
            let mut k = 0;
            while k < 8 {
                c = if c & 1 != 0 { (c >> 1) ^ 0x82F6_3B78 } else { c >> 1 };
                k += 1;
            }
            t[i] = c;
            i += 1;
        }
        t
    };
    !data
        .iter()
        .fold(!0u32, |c, &b| TABLE[((c ^ b as u32) & 0xff) as usize] ^ (c >> 8))
}

/// The masked CRC TFRecord stores (a CRC of data that holds CRCs stays informative).
fn masked(crc: u32) -> u32 {
    crc.rotate_right(15).wrapping_add(0xa282_ead8)
}

fn varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

/// A length-delimited field: key, length, bytes.
fn bytes_field(out: &mut Vec<u8>, field: u64, bytes: &[u8]) {
    varint(out, (field << 3) | 2);
    varint(out, bytes.len() as u64);
    out.extend_from_slice(bytes);
}

/// One Event message: wall time, step, and either the file version or scalar summaries.
fn event(wall_time: f64, step: i64, file_version: Option<&str>, scalars: &[(&str, f64)]) -> Vec<u8> {
    let mut e = Vec::with_capacity(32 + 24 * scalars.len());
    e.push(0x09); // field 1, fixed64
    e.extend_from_slice(&wall_time.to_le_bytes());
    e.push(0x10); // field 2, varint
    varint(&mut e, step as u64);
    if let Some(v) = file_version {
        bytes_field(&mut e, 3, v.as_bytes());
    }
    if !scalars.is_empty() {
        let mut summary = Vec::new();
        for (tag, value) in scalars {
            let mut v = Vec::with_capacity(tag.len() + 8);
            bytes_field(&mut v, 1, tag.as_bytes());
            v.push(0x15); // field 2, fixed32
            v.extend_from_slice(&(*value as f32).to_le_bytes());
            bytes_field(&mut summary, 1, &v);
        }
        bytes_field(&mut e, 5, &summary);
    }
    e
}

/// One TFRecord: framing around `data`.
fn record(data: &[u8]) -> Vec<u8> {
    let len = (data.len() as u64).to_le_bytes();
    let mut r = Vec::with_capacity(data.len() + 16);
    r.extend_from_slice(&len);
    r.extend_from_slice(&masked(crc32c(&len)).to_le_bytes());
    r.extend_from_slice(data);
    r.extend_from_slice(&masked(crc32c(data)).to_le_bytes());
    r
}

/// A scalar event stream over any writer (a file in the run directory).
pub struct EventWriter<W: Write> {
    out: W,
}

impl<W: Write> EventWriter<W> {
    /// Starts a stream: writes the file-version event TensorBoard expects first.
    pub fn new(mut out: W, wall_time: f64) -> std::io::Result<Self> {
        out.write_all(&record(&event(wall_time, 0, Some("brain.Event:2"), &[])))?;
        Ok(EventWriter { out })
    }

    /// Scalars at env step `step`; non-finite values are left out (TensorBoard would draw
    /// nothing sensible for them), and a record with none left is not written.
    pub fn scalars(&mut self, step: u64, wall_time: f64, scalars: &[(&str, f64)]) -> std::io::Result<()> {
        let finite: Vec<(&str, f64)> = scalars.iter().copied().filter(|(_, v)| v.is_finite()).collect();
        if finite.is_empty() {
            return Ok(());
        }
        self.out
            .write_all(&record(&event(wall_time, step as i64, None, &finite)))
    }

    /// Continues a stream that already holds its file-version event (an appended file).
    pub fn resume(out: W) -> Self {
        EventWriter { out }
    }

    /// The writer back (an in-memory stream's bytes).
    pub fn into_inner(self) -> W {
        self.out
    }

    /// Pushes buffered records to the writer's sink.
    pub fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }
}

/// The event file of a run directory (`tensorboard --logdir runs` shows every run).
pub const EVENTS_FILE: &str = "events.out.tfevents.hyar";

/// One log row as scalars: its env step, its wall-clock seconds, and (tag, value) pairs.
pub type RowScalars = (u64, f64, Vec<(String, f64)>);

/// The scalars of one CSV log row: every column but the step, the episode count and the wall
/// clock, under `<prefix>/<column>` (empty fields left out), at the row's `total_steps`.
/// Returns the step, the row's wall-clock seconds and the scalars; `None` for a row that is
/// not `header`'s.
pub fn row_scalars(prefix: &str, header: &str, line: &str) -> Option<RowScalars> {
    let (mut step, mut wall, mut out) = (None, 0.0, Vec::new());
    let names: Vec<&str> = header.trim_end().split(',').collect();
    let fields: Vec<&str> = line.trim_end().split(',').collect();
    if names.len() != fields.len() {
        return None;
    }
    for (name, field) in names.into_iter().zip(fields) {
        match name {
            "total_steps" => step = field.parse().ok(),
            "wall_s" => wall = field.parse().ok()?,
            "episode" => {}
            _ if field.is_empty() => {}
            _ => out.push((format!("{prefix}/{name}"), field.parse().ok()?)),
        }
    }
    Some((step?, wall, out))
}

impl<W: Write> EventWriter<W> {
    /// The scalars of a CSV log row (see [`row_scalars`]), stamped `anchor + wall_s` (Unix
    /// seconds); a row that does not parse is left out.
    pub fn row(&mut self, prefix: &str, header: &str, line: &str, anchor: f64) -> std::io::Result<()> {
        match row_scalars(prefix, header, line) {
            Some((step, wall, scalars)) => {
                let tagged: Vec<(&str, f64)> = scalars.iter().map(|(t, v)| (t.as_str(), *v)).collect();
                self.scalars(step, anchor + wall, &tagged)
            }
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_csv_row_becomes_its_columns_at_its_step() {
        let header = "episode,total_steps,return,repr_loss,wall_s\n";
        let (step, wall, s) = row_scalars("train", header, "3,120,-1.5,,7.5\n").unwrap();
        assert_eq!((step, wall), (120, 7.5));
        assert_eq!(s, vec![("train/return".to_string(), -1.5)]);
        assert!(row_scalars("train", header, "3,120,-1.5,7.5\n").is_none());
        assert!(row_scalars("train", header, "3,x,-1.5,,7.5\n").is_none());
    }

    #[test]
    fn crc32c_matches_its_check_values() {
        // The CRC catalogue's check value for CRC-32C, and RFC 3720's 32 zero bytes.
        assert_eq!(crc32c(b"123456789"), 0xE306_9283);
        assert_eq!(crc32c(&[0u8; 32]), 0x8A91_36AA);
        assert_eq!(crc32c(&[0xffu8; 32]), 0x62A8_AB43);
        assert_eq!(crc32c(b""), 0);
    }

    #[test]
    fn records_are_framed_with_lengths_and_checksums() {
        let mut buf = Vec::new();
        let mut w = EventWriter::new(&mut buf, 1.5).unwrap();
        w.scalars(7, 2.0, &[("eval/score", 0.25), ("nan", f64::NAN)]).unwrap();
        w.scalars(8, 2.0, &[("nan", f64::NAN)]).unwrap();
        let mut at = 0;
        let mut datas = Vec::new();
        while at < buf.len() {
            let len = u64::from_le_bytes(buf[at..at + 8].try_into().unwrap()) as usize;
            let crc_len = u32::from_le_bytes(buf[at + 8..at + 12].try_into().unwrap());
            assert_eq!(crc_len, masked(crc32c(&buf[at..at + 8])));
            let data = &buf[at + 12..at + 12 + len];
            let crc = u32::from_le_bytes(buf[at + 12 + len..at + 16 + len].try_into().unwrap());
            assert_eq!(crc, masked(crc32c(data)));
            datas.push(data.to_vec());
            at += 16 + len;
        }
        assert_eq!(at, buf.len());
        // The version event, then one scalar event (the all-NaN record is not written).
        assert_eq!(datas.len(), 2);
        assert!(datas[0].windows(13).any(|w| w == b"brain.Event:2"));
        let d = &datas[1];
        assert_eq!(&d[..9], &[&[0x09u8][..], &2.0f64.to_le_bytes()].concat()[..]);
        assert_eq!(&d[9..11], &[0x10, 7]);
        assert!(d.windows(10).any(|w| w == b"eval/score"));
        assert!(d.windows(4).any(|w| w == 0.25f32.to_le_bytes()));
        assert!(!d.windows(3).any(|w| w == b"nan"));
    }
}
