#!/usr/bin/env bash
# Rebuild a shipped model from the coach pack, exactly as it was built:
#   1. FAMILY=graph (the default, graph-v2): train the style encoder alone with the contrastive loss
#      (scripts/train_encoder.py, ~2 min on 1 thread), then build the motion graph from the pack's train
#      splits (scripts/build_graph.py: cleaning, one body, transitions; ~1 min);
#      REDISTRIBUTABLE=1 builds it from only the clips whose terms allow sharing it (graph-open);
#      FAMILY=gendance: train CONFIG on ../shared/data/coach-v1 (about 35-55 min with 1 thread);
#   2. copy the final model to models/NAME.pt,
#   3. fit a style file for every style of the pack with `choreo fit-style` into models/styles/NAME/
#      (the clips' local paths and moves are dropped from the shipped files: the model's bank has the moves),
#   4. add NAME with the sha256 of the weights to models/registry.json (DEFAULT=1 makes it the default).
# usage: [NAME=graph-v2] [FAMILY=graph] [CONFIG=choreo] [STEPS=2400] [DEFAULT=1] [SKIP_TRAIN=1] scripts/build_default_model.sh [RUN_DIR]
#   graph-v2 (the default): NAME=graph-v2 FAMILY=graph
#   graph-open (shareable): NAME=graph-open FAMILY=graph REDISTRIBUTABLE=1 DEFAULT=0
#   gendance-v2: NAME=gendance-v2 FAMILY=gendance CONFIG=choreo DEFAULT=0
#   gendance-v1 (the paper's config): NAME=gendance-v1 FAMILY=gendance CONFIG=paper DEFAULT=0
# SKIP_TRAIN=1 reuses a finished RUN_DIR (default /tmp/choreo-NAME).
set -euo pipefail
cd "$(dirname "$0")/.."
PACK=${CHOREO_PACK:-../shared/data/coach-v1}
NAME=${NAME:-graph-v2}
FAMILY=${FAMILY:-graph}
CONFIG=${CONFIG:-choreo}
PY=${PYTHON:-python3}
[ -x .venv/bin/python ] && PY=.venv/bin/python
CHOREO=choreo
[ -x .venv/bin/choreo ] && CHOREO=.venv/bin/choreo
STEPS=${STEPS:-2400}
DEFAULT=${DEFAULT:-1}
RUN=${1:-/tmp/choreo-$NAME}

if [ "${SKIP_TRAIN:-0}" != 1 ]; then
  mkdir -p "$RUN"
  if [ "$FAMILY" = graph ]; then
    OPEN=()
    [ "${REDISTRIBUTABLE:-0}" = 1 ] && OPEN=(--redistributable)
    "$PY" scripts/train_encoder.py "$PACK" "$RUN/encoder.pt" --steps 2000 --seed 0 --cache "$RUN/cache" --force "${OPEN[@]}"
    "$PY" scripts/build_graph.py "$PACK" "$RUN/encoder.pt" "$RUN/model.pt" --cache "$RUN/cache" --force "${OPEN[@]}"
  else
    "$CHOREO" train "$PACK" -o "$RUN" --config "$CONFIG" --steps "$STEPS" --seed 0 --threads 1
  fi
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
STYLES=$("$PY" -c "import torch,sys; print(' '.join(torch.load(sys.argv[1], weights_only=True)['extra']['styles']))" "models/$NAME.pt")
for style in $STYLES; do
  dir="$PACK/$style"
  "$CHOREO" fit-style "$dir" --name "$style" --out "models/styles/$NAME/$style.json" --model "models/$NAME.pt" \
    --description "$(describe "$style")" --force --quiet
done
python3 - "$NAME" "$CONFIG" "$DEFAULT" "$FAMILY" <<'PY'
import glob, hashlib, json, os, sys
name, config, make_default, family = sys.argv[1], sys.argv[2], sys.argv[3] == "1", sys.argv[4]
for style_file in glob.glob(f"models/styles/{name}/*.json"):  # no local paths in shipped files
    data = json.load(open(style_file))
    for clip in data.get("clips", []):
        clip.pop("path", None)
    data.pop("moves", None)  # the model's bank has them; the pack's motion is not copied into style files
    open(style_file + ".tmp", "w").write(json.dumps(data, indent=2) + "\n")
    os.replace(style_file + ".tmp", style_file)
path = "models/registry.json"
registry = json.load(open(path)) if os.path.exists(path) else {"format_version": 1, "default": None, "models": {}}
sha = hashlib.sha256(open(f"models/{name}.pt", "rb").read()).hexdigest()
what = {"paper": "GenDance paper config", "choreo": "GenDance + FiLM style conditioning, beat-accent, pose-spread and style-consistency losses"}
if family == "graph":
    description = ("motion graph: one dancer, real coach moves chosen by the style embedding, planned over the whole song, "
                   "joined where the poses match; built from the coach-v1 pack")
else:
    description = f"{what.get(config, config)}, trained on the coach-v1 pack (10 styles, 67 min)"
registry["models"][name] = {"file": f"{name}.pt", "sha256": sha, "styles": f"styles/{name}", "description": description}
if make_default or registry.get("default") is None:
    registry["default"] = name
tmp = path + ".tmp"
open(tmp, "w").write(json.dumps(registry, indent=2) + "\n")
os.replace(tmp, path)
print(f"{path}: {name} sha256 {sha} (default: {registry['default']})")
PY
du -sh models
