#!/usr/bin/env bash
# Batch-produce dances: every song in a folder, in several styles, each rendered to MP4.
# A bad song does not stop the batch: choreo reports it at the end and exits 1.
#   usage: examples/batch.sh [--skip-existing] SONG_DIR OUT_DIR [STYLE...]
# --skip-existing resumes an interrupted batch: songs whose outputs are all there are skipped.
# choreo is taken from $CHOREO if set, else the project's .venv (the README's install), else PATH.
set -u
shopt -s nullglob
usage="usage: batch.sh [--skip-existing] SONG_DIR OUT_DIR [STYLE...]"
resume=()
if [ "${1:-}" = "--skip-existing" ]; then resume=(--skip-existing); shift; fi
songs=${1:?$usage}
out=${2:?$usage}
shift 2
if [ $# -gt 0 ]; then styles=("$@"); else styles=(locking popping anime); fi
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
if [ -n "${CHOREO:-}" ]; then choreo=$CHOREO
elif [ -x "$here/../.venv/bin/choreo" ]; then choreo=$here/../.venv/bin/choreo
elif command -v choreo >/dev/null; then choreo=choreo
else echo "choreo not found: install it (see README) into $here/../.venv, activate its venv, or set CHOREO" >&2; exit 1
fi
files=("$songs"/*.{wav,mp3,flac,ogg,m4a})
[ ${#files[@]} -gt 0 ] || { echo "no songs in $songs" >&2; exit 1; }
status=0
n=0
for style in "${styles[@]}"; do
  n=$((n + 1))
  echo "[$n/${#styles[@]}] $style: ${#files[@]} song(s) -> $out/$style" >&2
  # One call per style for all songs: the model loads once; choreo prints a "wrote" line per song.
  "$choreo" generate "${files[@]}" --style "$style" --seed 1 --render -o "$out/$style" "${resume[@]}" || status=1
done
exit $status
