#!/usr/bin/env bash
# Copies a trained run into models/<name>/ so it can be committed, played and resumed:
# config.toml (robot path made repo-relative), metrics.csv, and the best and the newest
# checkpoint (weights + metadata). `render-episode --run models/<name>` plays it;
# `broker train --resume models/<name>` would continue training there.
#   bash scripts/export_model.sh runs/<run> <name>
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
run="${1:?usage: export_model.sh <run dir> <name>}"
name="${2:?usage: export_model.sh <run dir> <name>}"
out="$DRIBBLE_ROOT/models/$name"
[ -f "$run/config.toml" ] || { echo "export_model: $run/config.toml not found" >&2; exit 2; }
newest=$(ls "$run"/checkpoints/ckpt-*.msgpack 2>/dev/null | sort | tail -n 1)
[ -n "$newest" ] || { echo "export_model: no checkpoint in $run/checkpoints" >&2; exit 2; }
rm -rf "$out"
mkdir -p "$out/checkpoints"
sed -E "s|^robot = \".*/(assets/[^\"]+)\"|robot = \"\1\"|" "$run/config.toml" > "$out/config.toml"
cp "$run/metrics.csv" "$out/"
cp "${newest%.msgpack}.safetensors" "$newest" "$out/checkpoints/"
for f in best.safetensors best.msgpack; do
  [ -f "$run/checkpoints/$f" ] && cp "$run/checkpoints/$f" "$out/checkpoints/"
done
echo "exported $run to $out ($(du -sh "$out" | cut -f1))"
