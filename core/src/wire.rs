//! `#[repr(C)]` headers that precede every `[f32]` sample on the wire, with their version.

use iceoryx2::prelude::ZeroCopySend;

/// Version of every header in this module. Bump it whenever a field is added, removed, moved or
/// changes meaning; receivers refuse samples whose version differs.
pub const WIRE_VERSION: u32 = 8;

/// Header of one rollout chunk: `n_steps` steps of `env_count` environments from one worker.
///
/// The `[f32]` payload that follows is laid out as described by the layout whose hash is
/// `layout_hash`; the transport only checks that the hash and the length match what the receiver
/// expects, it never reinterprets a mismatched sample.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("dribble::RolloutHeader")]
pub struct RolloutHeader {
    /// [`WIRE_VERSION`] of the writer.
    pub wire_version: u32,
    /// Index of the worker process that produced the chunk.
    pub worker_id: u32,
    /// Hash of the payload layout (observation sizes, field order); see [`layout_hash`].
    pub layout_hash: u64,
    /// Per-publisher sequence number, starting at 0 and increasing by one per chunk.
    pub seq: u64,
    /// Version of the policy weights that produced the actions in this chunk.
    pub policy_version: u64,
    /// First environment index (global across workers) covered by this chunk.
    pub env_begin: u32,
    /// Number of environments in this chunk.
    pub env_count: u32,
    /// Number of time steps per environment in this chunk.
    pub n_steps: u32,
    /// Actor observation size.
    pub obs_dim: u32,
    /// Critic (privileged) observation size.
    pub critic_obs_dim: u32,
    /// Action size.
    pub act_dim: u32,
    /// Number of `f32` in the payload.
    pub payload_len: u64,
    /// Optional checksum of the payload bits ([`payload_checksum`]), 0 when not computed.
    pub checksum: u64,
    /// Bit set of `ROLLOUT_FLAG_*`.
    pub flags: u32,
    /// The curriculum stage the chunk was collected in (`WeightsHeader::task_stage`).
    pub task_stage: u32,
    /// Nanoseconds the worker spent on this chunk per stage, indexed by
    /// `crate::stages::Stage as usize` (the wait for weights before it included).
    pub stage_ns: [u64; crate::stages::Stage::COUNT],
    /// What the worker's envs counted during this chunk, indexed by
    /// `crate::env_counts::EnvCount as usize`.
    pub env_counts: [u64; crate::env_counts::EnvCount::COUNT],
}

/// The publisher asks the subscriber to acknowledge this chunk (connection handshake).
pub const ROLLOUT_FLAG_ACK_REQUEST: u32 = 1;

/// Header of one weight broadcast: the flattened policy parameters.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("dribble::WeightsHeader")]
pub struct WeightsHeader {
    /// [`WIRE_VERSION`] of the writer.
    pub wire_version: u32,
    /// Differs between two starts of the publisher: a learner resumed from a checkpoint counts
    /// versions again from there, so `(publisher_epoch, policy_version)` identifies the weights.
    pub publisher_epoch: u32,
    /// Hash of the parameter layout (names and shapes in order); see [`layout_hash`].
    pub layout_hash: u64,
    /// Policy version, increasing by one per learner update.
    pub policy_version: u64,
    /// Number of `f32` in the payload.
    pub payload_len: u64,
    /// Publication time in nanoseconds since the Unix epoch (for latency measurements).
    pub published_unix_ns: u64,
    /// The curriculum stage the workers must collect in (`dribble_task::curriculum`; 1 for
    /// tasks without stages).
    pub task_stage: u32,
    /// Zero.
    pub reserved: u32,
}

const _: () = assert!(core::mem::size_of::<RolloutHeader>() == 80 + 8 * (crate::stages::Stage::COUNT + crate::env_counts::EnvCount::COUNT));
const _: () = assert!(core::mem::size_of::<WeightsHeader>() == 48);

/// FNV-1a over a sequence of byte strings; the one hash used for layouts and payload checksums.
#[must_use]
pub fn fnv1a(parts: &[&[u8]]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for part in parts {
        for &b in *part {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
        // Separator so that ["ab", "c"] and ["a", "bc"] hash differently.
        h ^= 0xff;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// Hash of a layout described by named fields with their sizes, in order.
#[must_use]
pub fn layout_hash(fields: &[(&str, usize)]) -> u64 {
    let mut h = fnv1a(&[b"dribble-layout", &WIRE_VERSION.to_le_bytes()]);
    for (name, len) in fields {
        h ^= fnv1a(&[name.as_bytes(), &(*len as u64).to_le_bytes()]);
        h = h.rotate_left(17).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    }
    h
}

/// Checksum of an `f32` slice over its bit patterns (NaNs included), 64 bits at a time.
#[must_use]
pub fn payload_checksum(xs: &[f32]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut chunks = xs.chunks_exact(2);
    for c in &mut chunks {
        let w = u64::from(c[0].to_bits()) | (u64::from(c[1].to_bits()) << 32);
        h = (h ^ w).wrapping_mul(0x0100_0000_01b3).rotate_left(29);
    }
    for x in chunks.remainder() {
        h = (h ^ u64::from(x.to_bits())).wrapping_mul(0x0100_0000_01b3).rotate_left(29);
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_hash_depends_on_names_sizes_and_order() {
        let a = layout_hash(&[("obs", 3), ("act", 1)]);
        assert_ne!(a, layout_hash(&[("act", 1), ("obs", 3)]));
        assert_ne!(a, layout_hash(&[("obs", 4), ("act", 1)]));
        assert_ne!(a, layout_hash(&[("ob", 3), ("act", 1)]));
        assert_eq!(a, layout_hash(&[("obs", 3), ("act", 1)]));
    }

    #[test]
    fn checksum_sees_a_single_flipped_bit() {
        let xs: Vec<f32> = (0..1001).map(|i| i as f32 * 0.5).collect();
        let mut ys = xs.clone();
        ys[777] = f32::from_bits(ys[777].to_bits() ^ 1);
        assert_ne!(payload_checksum(&xs), payload_checksum(&ys));
        ys[1000] = f32::from_bits(ys[1000].to_bits() ^ 4);
        assert_ne!(payload_checksum(&xs), payload_checksum(&ys));
    }
}
