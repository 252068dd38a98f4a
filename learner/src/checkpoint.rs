//! Checkpoints: weights as safetensors, metadata as MessagePack with named fields, both written
//! atomically (temp file, fsync, rename, fsync of the directory); the last K and the best kept.

use std::fs::{self, File};
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use tch::nn;

use crate::model::ModelSpec;

/// What a checkpoint records besides the weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckpointMeta {
    /// Iterations completed.
    pub iteration: u64,
    /// Version of the policy in the weights.
    pub policy_version: u64,
    /// Env steps consumed so far.
    pub env_steps: u64,
    /// Learning rate at save time.
    pub learning_rate: f64,
    /// Mean return of the last 20 episodes at save time (NaN if none yet).
    pub mean_return: f64,
    /// Best mean return so far.
    pub best_return: f64,
    /// Wall-clock seconds of training so far.
    pub wall_time_s: f64,
    /// Network shapes (checked against the config on resume).
    pub model: ModelSpec,
    /// The resolved config, as TOML.
    pub config_toml: String,
    /// Note: Adam moments are not saved (tch has no API for it); a resume restarts them.
    pub optimizer_state_saved: bool,
}

fn sync_dir(dir: &Path) {
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
}

fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension("tmp");
    {
        let mut f = File::create(&tmp).with_context(|| format!("create {}", tmp.display()))?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    fs::rename(&tmp, path)?;
    if let Some(dir) = path.parent() {
        sync_dir(dir);
    }
    Ok(())
}

fn names(dir: &Path, stem: &str) -> (PathBuf, PathBuf) {
    (dir.join(format!("{stem}.safetensors")), dir.join(format!("{stem}.msgpack")))
}

/// Saves `vs` and `meta` as `ckpt-<iteration>`; the metadata file is written last, so its
/// presence marks a complete checkpoint. Keeps the newest `keep` and, when `is_best`, `best`.
pub fn save(dir: &Path, vs: &nn::VarStore, meta: &CheckpointMeta, keep: usize, is_best: bool) -> Result<PathBuf> {
    fs::create_dir_all(dir)?;
    let stem = format!("ckpt-{:08}", meta.iteration);
    let (weights, meta_path) = names(dir, &stem);
    // VarStore picks the format from the extension, so the temp name ends in .safetensors.
    let tmp = dir.join(format!(".tmp-{stem}.safetensors"));
    vs.save(&tmp).with_context(|| format!("save weights to {}", tmp.display()))?;
    File::open(&tmp)?.sync_all()?;
    fs::rename(&tmp, &weights)?;
    sync_dir(dir);
    let bytes = rmp_serde::to_vec_named(meta)?;
    write_atomic(&meta_path, &bytes)?;
    if is_best {
        let (bw, bm) = names(dir, "best");
        let tmpw = dir.join(".tmp-best.safetensors");
        fs::copy(&weights, &tmpw)?;
        File::open(&tmpw)?.sync_all()?;
        fs::rename(&tmpw, &bw)?;
        write_atomic(&bm, &bytes)?;
    }
    let mut all = list(dir)?;
    all.sort();
    while all.len() > keep {
        let (w, m) = names(dir, &format!("ckpt-{:08}", all.remove(0)));
        let _ = fs::remove_file(m);
        let _ = fs::remove_file(w);
    }
    Ok(weights)
}

/// Iterations of the complete checkpoints in `dir`.
pub fn list(dir: &Path) -> Result<Vec<u64>> {
    let mut out = Vec::new();
    let Ok(entries) = fs::read_dir(dir) else { return Ok(out) };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if let Some(n) = name.strip_prefix("ckpt-").and_then(|s| s.strip_suffix(".msgpack")) {
            if let Ok(it) = n.parse::<u64>() {
                if dir.join(format!("ckpt-{n}.safetensors")).exists() {
                    out.push(it);
                }
            }
        }
    }
    Ok(out)
}

/// The newest complete checkpoint: its weights path and metadata.
pub fn latest(dir: &Path) -> Result<Option<(PathBuf, CheckpointMeta)>> {
    let Some(it) = list(dir)?.into_iter().max() else { return Ok(None) };
    let (w, m) = names(dir, &format!("ckpt-{it:08}"));
    let bytes = fs::read(&m).with_context(|| format!("read {}", m.display()))?;
    let meta: CheckpointMeta = rmp_serde::from_slice(&bytes).with_context(|| format!("decode {}", m.display()))?;
    Ok(Some((w, meta)))
}
