//! TensorBoard event files without TensorFlow: TFRecord framing (masked CRC-32C) around
//! hand-encoded `Event { wall_time, step, summary { value { tag, simple_value } } }` protobufs.

use std::fs::File;
use std::io::Write;
use std::path::Path;

use anyhow::{Context, Result};

/// CRC-32C (Castagnoli), bitwise table-free form: event files are small.
fn crc32c(data: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in data {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 { (crc >> 1) ^ 0x82f6_3b78 } else { crc >> 1 };
        }
    }
    !crc
}

fn masked_crc(data: &[u8]) -> u32 {
    let c = crc32c(data);
    (c.rotate_right(15)).wrapping_add(0xa282_ead8)
}

fn varint(mut v: u64, out: &mut Vec<u8>) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

fn key(field: u32, wire: u8, out: &mut Vec<u8>) {
    varint(u64::from(field << 3 | u32::from(wire)), out);
}

fn bytes_field(field: u32, data: &[u8], out: &mut Vec<u8>) {
    key(field, 2, out);
    varint(data.len() as u64, out);
    out.extend_from_slice(data);
}

/// Writes scalars to `events.out.tfevents.<secs>.dribble` in a directory.
#[derive(Debug)]
pub struct EventWriter {
    file: File,
    path: std::path::PathBuf,
}

impl EventWriter {
    /// Creates a new event file in `dir`.
    pub fn create(dir: &Path) -> Result<Self> {
        std::fs::create_dir_all(dir).with_context(|| crate::checkpoint::io_context("create", dir))?;
        let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
        let path = dir.join(format!("events.out.tfevents.{secs}.dribble"));
        let file = File::create(&path).with_context(|| crate::checkpoint::io_context("create", &path))?;
        let mut w = Self { file, path };
        let mut ev = Vec::new();
        key(1, 1, &mut ev);
        ev.extend_from_slice(&(secs as f64).to_le_bytes());
        bytes_field(3, b"brain.Event:2", &mut ev);
        w.record(&ev)?;
        Ok(w)
    }

    fn record(&mut self, data: &[u8]) -> Result<()> {
        let len = (data.len() as u64).to_le_bytes();
        let mut framed = Vec::with_capacity(data.len() + 16);
        framed.extend_from_slice(&len);
        framed.extend_from_slice(&masked_crc(&len).to_le_bytes());
        framed.extend_from_slice(data);
        framed.extend_from_slice(&masked_crc(data).to_le_bytes());
        self.file.write_all(&framed).with_context(|| crate::checkpoint::io_context("write", &self.path))
    }

    /// Writes one event with a scalar per `(tag, value)` at `step`; NaNs are skipped.
    pub fn scalars(&mut self, step: i64, wall_time: f64, values: &[(&str, f64)]) -> Result<()> {
        let mut summary = Vec::new();
        for (tag, v) in values {
            if !v.is_finite() {
                continue;
            }
            let mut val = Vec::new();
            bytes_field(1, tag.as_bytes(), &mut val);
            key(2, 5, &mut val);
            val.extend_from_slice(&(*v as f32).to_le_bytes());
            bytes_field(1, &val, &mut summary);
        }
        let mut ev = Vec::new();
        key(1, 1, &mut ev);
        ev.extend_from_slice(&wall_time.to_le_bytes());
        key(2, 0, &mut ev);
        varint(step as u64, &mut ev);
        bytes_field(5, &summary, &mut ev);
        self.record(&ev)?;
        self.file.flush().with_context(|| crate::checkpoint::io_context("write", &self.path))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32c_matches_the_standard_check_value() {
        assert_eq!(crc32c(b"123456789"), 0xe306_9283);
    }

    #[test]
    fn varints_encode_like_protobuf() {
        let mut v = Vec::new();
        varint(300, &mut v);
        assert_eq!(v, [0xac, 0x02]);
    }
}
