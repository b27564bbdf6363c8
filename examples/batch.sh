#!/usr/bin/env bash
# Batch-produce dances: every song in a folder, in several styles, each rendered to MP4.
# One `choreo generate` call makes them all: the model loads once and each song's music is read once
# for all its styles. A bad song does not stop the batch: choreo reports it at the end and exits 1.
#   usage: examples/batch.sh [--skip-existing] SONG_DIR OUT_DIR [STYLE...]
# Outputs: OUT_DIR/<song>.<style>.npy, .json and .mp4; choreo prints a "wrote" line per dance.
# --skip-existing resumes an interrupted batch: dances whose outputs are all there are skipped.
# Ctrl-C, `kill` or a closed terminal stop the whole batch: the signal is passed on to choreo, which
# removes what it had half-written, and the script then ends by that signal (exit 130, 143 or 129).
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
style_args=()
for style in "${styles[@]}"; do style_args+=(--style "$style"); done

child=
stop() {  # $1: the signal that stops the batch
  trap '' INT TERM HUP  # once is enough: a second Ctrl-C does not break off choreo's cleanup
  if [ -n "$child" ]; then
    # choreo runs in the background (so that this trap runs at once), where bash makes it ignore
    # Ctrl-C: it is told with SIGTERM (or the SIGHUP that came), and cleans up before it ends.
    if [ "$1" = HUP ]; then kill -HUP "$child" 2>/dev/null; else kill -TERM "$child" 2>/dev/null; fi
    wait "$child"
  fi
  trap - "$1"
  kill -"$1" $$  # end by the signal, so that whatever runs this script stops too
}
trap 'stop INT' INT
trap 'stop TERM' TERM
trap 'stop HUP' HUP

echo "${#files[@]} song(s) x ${#styles[@]} style(s) -> $out" >&2
"$choreo" generate "${files[@]}" "${style_args[@]}" --seed 1 --render -o "$out" "${resume[@]}" &
child=$!
wait "$child"
status=$?
child=
exit $status
