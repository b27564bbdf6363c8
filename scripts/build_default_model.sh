#!/usr/bin/env bash
# Rebuild the shipped default model from the coach pack, exactly as it was built:
#   1. train the paper config on ../shared/data/coach-v1 (about 45 min on 2 cores, 1 thread),
#   2. copy the final weights into models/,
#   3. fit a style file for every style of the pack with `choreo fit-style`,
#   4. write models/registry.json with the sha256 of the weights.
# usage: scripts/build_default_model.sh [RUN_DIR] (default /tmp/choreo-default); set SKIP_TRAIN=1 to
# reuse a finished RUN_DIR.
set -euo pipefail
cd "$(dirname "$0")/.."
PACK=${CHOREO_PACK:-../shared/data/coach-v1}
RUN=${1:-/tmp/choreo-default}
NAME=gendance-v1
STEPS=${STEPS:-2400}

if [ "${SKIP_TRAIN:-0}" != 1 ]; then
  choreo train "$PACK" -o "$RUN" --config paper --steps "$STEPS" --seed 0 --threads 1
fi
mkdir -p models/styles
cp "$RUN/model.pt" "models/$NAME.pt"

describe() {
  case "$1" in
    popping) echo "popping: Motorica mocap, 2 dancers (beats only)";;
    locking) echo "locking: Motorica mocap (beats only)";;
    krump) echo "krump: Motorica mocap + AIST++ video keypoints";;
    hiphop) echo "hip-hop: Motorica mocap + AIST++ video keypoints (middle hip-hop)";;
    house) echo "house: AIST++ video keypoints";;
    anime) echo "anime: MMD keyframed dances (3D)";;
    idol) echo "idol: OpenPose of a K-pop-style dance video";;
    chacha) echo "cha-cha: Dance with Melody mocap, with songs";;
    rumba) echo "rumba: Dance with Melody mocap, with songs";;
    waltz) echo "waltz: Dance with Melody mocap, with songs (lowest quality: 4 frames per beat)";;
    *) echo "$1";;
  esac
}
for dir in "$PACK"/*/; do
  style=$(basename "$dir")
  [ "$style" = extra ] && continue
  choreo fit-style "$dir" --name "$style" --out "models/styles/$style.json" --model "models/$NAME.pt" \
    --description "$(describe "$style")" --force --quiet
done
python3 - "$NAME" <<'PY'
import hashlib, json, sys
name = sys.argv[1]
sha = hashlib.sha256(open(f"models/{name}.pt", "rb").read()).hexdigest()
registry = {
    "format_version": 1,
    "default": name,
    "models": {name: {"file": f"{name}.pt", "sha256": sha, "styles": "styles",
                      "description": "GenDance paper config trained on the coach-v1 pack (10 styles, 67 min)"}},
}
open("models/registry.json", "w").write(json.dumps(registry, indent=2) + "\n")
print(f"models/registry.json: {name} sha256 {sha}")
PY
du -sh models
