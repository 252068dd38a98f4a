#!/usr/bin/env bash
# Learner update throughput: the tch learner against the same update in PyTorch, one run.
#   scripts/bench_learner.sh [extra args for both, e.g. --epochs 2]
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$DRIBBLE_ROOT"
r=$(target/release/ppo-bench "$@"); echo "$r"
p=$(.venv/bin/python scripts/ppo_bench_torch.py "$@"); echo "$p"
rs=$(echo "$r" | sed 's/.*-> \([0-9]*\) .*/\1/'); ps=$(echo "$p" | sed 's/.*-> \([0-9]*\) .*/\1/')
python3 -c "print(f'tch/torch throughput ratio: {$rs/$ps:.3f}')"
