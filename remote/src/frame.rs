//! The bytes of one rollout chunk or one weights broadcast between hosts: a 16-byte frame
//! header (magic, wire version, per-host sequence number), the `#[repr(C)]` wire header as it
//! is in shared memory, then the `f32` payload in the host's byte order (little-endian on
//! every platform we run on; the wire version and the magic catch a mismatch).

use dribble_core::{RolloutHeader, WeightsHeader, WIRE_VERSION};

/// Magic of a rollout frame.
pub const ROLLOUT_MAGIC: [u8; 4] = *b"DRRC";
/// Magic of a weights frame.
pub const WEIGHTS_MAGIC: [u8; 4] = *b"DRWT";
/// Bytes before the wire header.
pub const PREFIX: usize = 16;

/// Why a frame was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// Too short or the wrong magic.
    #[error("not a dribble {what} frame ({len} bytes)")]
    Malformed { what: &'static str, len: usize },
    /// Written by another wire version.
    #[error("{what} frame of wire version {got} refused (this build speaks {expected})")]
    WireVersion { what: &'static str, expected: u32, got: u32 },
    /// The payload length disagrees with the header.
    #[error("{what} frame with {got} payload bytes refused (its header says {expected})")]
    Length { what: &'static str, expected: usize, got: usize },
}

/// Bytes of a `Copy` `#[repr(C)]` header without padding.
fn header_bytes<H: Copy>(h: &H) -> &[u8] {
    // SAFETY: the wire headers are `#[repr(C)]` with only integer fields and no padding (their
    // sizes are asserted in `dribble_core::wire`), so every byte is initialised.
    unsafe { std::slice::from_raw_parts((h as *const H).cast::<u8>(), std::mem::size_of::<H>()) }
}

fn read_header<H: Copy + Default>(bytes: &[u8]) -> H {
    let mut h = H::default();
    // SAFETY: `bytes` holds at least `size_of::<H>()` bytes (checked by the callers) and every bit
    // pattern is a valid value of the integer-only wire headers.
    unsafe {
        std::ptr::copy_nonoverlapping(bytes.as_ptr(), (&mut h as *mut H).cast::<u8>(), std::mem::size_of::<H>());
    }
    h
}

fn encode<H: Copy>(magic: [u8; 4], seq: u64, h: &H, payload: &[f32], wire_version: u32) -> Vec<u8> {
    let n = PREFIX + std::mem::size_of::<H>() + std::mem::size_of_val(payload);
    let mut out = Vec::with_capacity(n);
    out.extend_from_slice(&magic);
    out.extend_from_slice(&wire_version.to_le_bytes());
    out.extend_from_slice(&seq.to_le_bytes());
    out.extend_from_slice(header_bytes(h));
    // SAFETY: f32 has no padding; the slice is viewed as its bytes for one copy.
    out.extend_from_slice(unsafe { std::slice::from_raw_parts(payload.as_ptr().cast::<u8>(), std::mem::size_of_val(payload)) });
    out
}

/// A decoded frame: sequence number, wire header and the payload bytes (`f32`s, maybe unaligned).
#[derive(Debug)]
pub struct Frame<'a, H> {
    /// Per-host sequence number (0 for weights).
    pub seq: u64,
    /// The wire header.
    pub header: H,
    /// The payload's bytes.
    pub payload: &'a [u8],
}

/// Reads and checks a frame's prefix and wire header from `r`, a frame of `len` bytes (magic,
/// wire version, that the payload length matches the header); the payload follows in `r`.
fn read_head<H: Copy + Default>(
    what: &'static str,
    magic: [u8; 4],
    r: &mut impl std::io::Read,
    len: usize,
    payload_len: impl Fn(&H) -> u64,
) -> Result<(u64, H), FrameError> {
    let mut head = vec![0u8; PREFIX + std::mem::size_of::<H>()];
    if len < head.len() || r.read_exact(&mut head).is_err() || head[..4] != magic {
        return Err(FrameError::Malformed { what, len });
    }
    let wire = u32::from_le_bytes([head[4], head[5], head[6], head[7]]);
    if wire != WIRE_VERSION {
        return Err(FrameError::WireVersion { what, expected: WIRE_VERSION, got: wire });
    }
    let mut seq = [0u8; 8];
    seq.copy_from_slice(&head[8..16]);
    let header: H = read_header(&head[PREFIX..]);
    let got = len - head.len();
    // A header's length is another host's word: one past what a byte count can hold is refused,
    // not wrapped round to a length that matches.
    let expected = usize::try_from(payload_len(&header)).ok().and_then(|n| n.checked_mul(4));
    if expected != Some(got) {
        return Err(FrameError::Length { what, expected: expected.unwrap_or(usize::MAX), got });
    }
    Ok((u64::from_le_bytes(seq), header))
}

fn decode<'a, H: Copy + Default>(
    what: &'static str,
    magic: [u8; 4],
    bytes: &'a [u8],
    payload_len: impl Fn(&H) -> u64,
) -> Result<Frame<'a, H>, FrameError> {
    let mut r = bytes;
    let (seq, header) = read_head(what, magic, &mut r, bytes.len(), payload_len)?;
    Ok(Frame { seq, header, payload: r })
}

/// A rollout chunk's frame.
#[must_use]
pub fn encode_rollout(seq: u64, h: &RolloutHeader, payload: &[f32]) -> Vec<u8> {
    encode(ROLLOUT_MAGIC, seq, h, payload, WIRE_VERSION)
}

/// A rollout frame written as if by another wire version: only for tests of the refusal path.
#[doc(hidden)]
#[must_use]
pub fn encode_rollout_as(seq: u64, h: &RolloutHeader, payload: &[f32], wire_version: u32) -> Vec<u8> {
    encode(ROLLOUT_MAGIC, seq, h, payload, wire_version)
}

/// Decodes a rollout frame.
pub fn decode_rollout(bytes: &[u8]) -> Result<Frame<'_, RolloutHeader>, FrameError> {
    decode("rollout", ROLLOUT_MAGIC, bytes, |h: &RolloutHeader| h.payload_len)
}

/// A weights broadcast's frame.
#[must_use]
pub fn encode_weights(h: &WeightsHeader, payload: &[f32]) -> Vec<u8> {
    encode(WEIGHTS_MAGIC, 0, h, payload, WIRE_VERSION)
}

/// Decodes a weights frame.
pub fn decode_weights(bytes: &[u8]) -> Result<Frame<'_, WeightsHeader>, FrameError> {
    decode("weights", WEIGHTS_MAGIC, bytes, |h: &WeightsHeader| h.payload_len)
}

/// Reads a rollout frame's prefix and header from `r`, a frame of `len` bytes (Zenoh's payload
/// may be in several slices: nothing is gathered into one buffer first); the payload follows in
/// `r`, to be read with [`read_payload`] straight into its destination.
pub fn read_rollout_head(r: &mut impl std::io::Read, len: usize) -> Result<(u64, RolloutHeader), FrameError> {
    read_head("rollout", ROLLOUT_MAGIC, r, len, |h: &RolloutHeader| h.payload_len)
}

/// Reads `dst.len()` floats' bytes from `r` into `dst`.
pub fn read_payload(r: &mut impl std::io::Read, dst: &mut [f32]) -> std::io::Result<()> {
    // SAFETY: f32 has no invalid bit patterns; `dst` is viewed as its bytes for one copy.
    let bytes = unsafe { std::slice::from_raw_parts_mut(dst.as_mut_ptr().cast::<u8>(), std::mem::size_of_val(dst)) };
    r.read_exact(bytes)
}

/// Copies payload bytes into `dst` (`dst.len() * 4 == src.len()`, checked by the decoder).
pub fn copy_payload(src: &[u8], dst: &mut [f32]) {
    assert_eq!(src.len(), std::mem::size_of_val(dst), "payload length checked by the decoder");
    // SAFETY: the lengths match (asserted) and `dst` is plain f32 memory; the source may be
    // unaligned, so it is copied bytewise.
    unsafe { std::ptr::copy_nonoverlapping(src.as_ptr(), dst.as_mut_ptr().cast::<u8>(), src.len()) };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rollout_frame_round_trips_and_a_foreign_or_short_one_is_refused() {
        let payload: Vec<f32> = (0..37).map(|i| i as f32 * 0.25).collect();
        let h = RolloutHeader { worker_id: 65, seq: 9, policy_version: 4, payload_len: 37, task_stage: 2, ..RolloutHeader::default() };
        let bytes = encode_rollout(12, &h, &payload);
        let f = decode_rollout(&bytes).expect("decode");
        assert_eq!((f.seq, f.header), (12, h));
        let mut back = vec![0.0f32; 37];
        copy_payload(f.payload, &mut back);
        assert_eq!(back, payload);

        let old = encode_rollout_as(0, &h, &payload, WIRE_VERSION - 1);
        assert_eq!(
            decode_rollout(&old).expect_err("an old frame"),
            FrameError::WireVersion { what: "rollout", expected: WIRE_VERSION, got: WIRE_VERSION - 1 }
        );
        assert!(matches!(decode_rollout(&bytes[..bytes.len() - 4]), Err(FrameError::Length { .. })));
        assert!(matches!(decode_rollout(&bytes[..10]), Err(FrameError::Malformed { .. })));
        assert!(matches!(decode_weights(&bytes), Err(FrameError::Malformed { .. })), "a rollout frame is no weights frame");

        // The streaming reader agrees with the slice decoder.
        let mut r: &[u8] = &bytes;
        assert_eq!(read_rollout_head(&mut r, bytes.len()).expect("head"), (12, h));
        let mut streamed = vec![0.0f32; 37];
        read_payload(&mut r, &mut streamed).expect("payload");
        assert_eq!(streamed, payload);
        let mut r: &[u8] = &old;
        assert!(matches!(read_rollout_head(&mut r, old.len()), Err(FrameError::WireVersion { .. })));
        let mut r: &[u8] = &bytes;
        assert!(matches!(read_rollout_head(&mut r, bytes.len() + 4), Err(FrameError::Length { .. })));
    }

    #[test]
    fn a_weights_frame_keeps_version_stage_and_time() {
        let h = WeightsHeader { policy_version: 7, task_stage: 2, published_unix_ns: 123, payload_len: 3, ..WeightsHeader::default() };
        let bytes = encode_weights(&h, &[1.0, 2.0, 3.0]);
        let f = decode_weights(&bytes).expect("decode");
        assert_eq!(f.header, h);
        assert_eq!(f.payload.len(), 12);
    }
}
