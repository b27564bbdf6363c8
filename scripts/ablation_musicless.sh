#!/usr/bin/env bash
# The README's ablation: train the paper config for 400 steps with and without the clips that have
# neither audio nor beats, and evaluate both on the same held-out music.
# usage: scripts/ablation_musicless.sh [WORK_DIR] (default /tmp/choreo-ablation)
set -euo pipefail
cd "$(dirname "$0")/.."
PACK=$(cd "${CHOREO_PACK:-../shared/data/coach-v1}" && pwd)
WORK=${1:-/tmp/choreo-ablation}
mkdir -p "$WORK/data-without"
python3 - "$PACK" "$WORK/data-without" <<'PY'
import json, os, sys
import numpy as np
src, dst = sys.argv[1], sys.argv[2]
manifest = json.load(open(f"{src}/manifest.json"))
manifest["clips"] = [c for c in manifest["clips"] if c.get("audio") or "beat_times" in np.load(f"{src}/{c['file']}").files]
json.dump(manifest, open(f"{dst}/manifest.json", "w"))
for style in sorted({c["style"] for c in manifest["clips"]}):
    if not os.path.exists(f"{dst}/{style}"):
        os.symlink(f"{src}/{style}", f"{dst}/{style}")  # links: nothing of the pack is copied
print(f"{len(manifest['clips'])} clips kept")
PY
choreo train "$PACK" -o "$WORK/with" --config paper --steps 400 --seed 0 --threads 1 --cache "$WORK/cache" --quiet
choreo train "$WORK/data-without" -o "$WORK/without" --config paper --steps 400 --seed 0 --threads 1 --cache "$WORK/cache" --quiet
for run in with without; do
  python benchmarks/evaluate_model.py --model "$WORK/$run/model.pt" --cache "$WORK/cache" --out-dir "$WORK/eval-$run" \
    --seeds 1 --tempi 100 --tempo-seconds 15 --force > "$WORK/eval-$run.md"
done
echo "tables: $WORK/eval-with.md $WORK/eval-without.md"
