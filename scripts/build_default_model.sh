#!/usr/bin/env bash
# Rebuild a shipped model from the coach pack, exactly as it was built:
#   1. train CONFIG on ../shared/data/coach-v1 (about 35-55 min on this 2-core machine with 1 thread),
#   2. copy the final weights to models/NAME.pt,
#   3. fit a style file for every style of the pack with `choreo fit-style` into models/styles/NAME/,
#   4. add NAME with the sha256 of the weights to models/registry.json (DEFAULT=1 makes it the default).
# usage: [NAME=gendance-v2] [CONFIG=choreo] [STEPS=2400] [DEFAULT=1] [SKIP_TRAIN=1] scripts/build_default_model.sh [RUN_DIR]
#   gendance-v2 (the default): NAME=gendance-v2 CONFIG=choreo
#   gendance-v1 (the paper's config): NAME=gendance-v1 CONFIG=paper DEFAULT=0
# SKIP_TRAIN=1 reuses a finished RUN_DIR (default /tmp/choreo-NAME).
set -euo pipefail
cd "$(dirname "$0")/.."
PACK=${CHOREO_PACK:-../shared/data/coach-v1}
NAME=${NAME:-gendance-v2}
CONFIG=${CONFIG:-choreo}
STEPS=${STEPS:-2400}
DEFAULT=${DEFAULT:-1}
RUN=${1:-/tmp/choreo-$NAME}

if [ "${SKIP_TRAIN:-0}" != 1 ]; then
  choreo train "$PACK" -o "$RUN" --config "$CONFIG" --steps "$STEPS" --seed 0 --threads 1
fi
mkdir -p "models/styles/$NAME"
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
  choreo fit-style "$dir" --name "$style" --out "models/styles/$NAME/$style.json" --model "models/$NAME.pt" \
    --description "$(describe "$style")" --force --quiet
done
python3 - "$NAME" "$CONFIG" "$DEFAULT" <<'PY'
import hashlib, json, os, sys
name, config, make_default = sys.argv[1], sys.argv[2], sys.argv[3] == "1"
path = "models/registry.json"
registry = json.load(open(path)) if os.path.exists(path) else {"format_version": 1, "default": None, "models": {}}
sha = hashlib.sha256(open(f"models/{name}.pt", "rb").read()).hexdigest()
what = {"paper": "GenDance paper config", "choreo": "GenDance + FiLM style conditioning, beat-accent, pose-spread and style-consistency losses"}
registry["models"][name] = {"file": f"{name}.pt", "sha256": sha, "styles": f"styles/{name}",
                            "description": f"{what.get(config, config)}, trained on the coach-v1 pack (10 styles, 67 min)"}
if make_default or registry.get("default") is None:
    registry["default"] = name
tmp = path + ".tmp"
open(tmp, "w").write(json.dumps(registry, indent=2) + "\n")
os.replace(tmp, path)
print(f"{path}: {name} sha256 {sha} (default: {registry['default']})")
PY
du -sh models
