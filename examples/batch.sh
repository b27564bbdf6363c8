#!/usr/bin/env bash
# Batch-produce dances: every song in a folder, in several styles, each rendered to MP4.
# A bad song does not stop the batch: choreo reports it at the end and exits 1.
#   usage: examples/batch.sh SONG_DIR OUT_DIR [STYLE...]
set -u
shopt -s nullglob
songs=${1:?usage: batch.sh SONG_DIR OUT_DIR [STYLE...]}
out=${2:?usage: batch.sh SONG_DIR OUT_DIR [STYLE...]}
shift 2
if [ $# -gt 0 ]; then styles=("$@"); else styles=(locking popping anime); fi
status=0
files=("$songs"/*.{wav,mp3,flac,ogg,m4a})
[ ${#files[@]} -gt 0 ] || { echo "no songs in $songs" >&2; exit 1; }
for style in "${styles[@]}"; do
  # One call per style for all songs: the model loads once.
  choreo generate "${files[@]}" --style "$style" --seed 1 --render -o "$out/$style" --quiet || status=1
done
exit $status
