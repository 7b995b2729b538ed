#!/usr/bin/env bash
# Issue 17's end-to-end check on real data: a real MPI job (relay + 2 render
# ranks) renders a scene of scripts/mni152/ on the MNI152 adaptive grid and
# streams it to the headless viewer; the streamed frame's floats (EXR) and
# display (PNG) must be byte-identical to `render-node render` of the same
# scene. The grid is not in git (see README.md here): run this from the
# directory that holds mni-adaptive-20.sgrid.
#
#   bash scripts/mni152/streamed-check.sh [SIZE] [SCENE...]   (default 128, both scenes)
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
source "$here/../common.sh"
mpi_environment
bin="$(release_bin)"
size="${1:-128}"
shift || true
scenes=("$@")
[ ${#scenes[@]} -gt 0 ] || scenes=("$here/adaptive-xray.toml" "$here/adaptive-volume.toml")
[ -f mni-adaptive-20.sgrid ] || { echo "no mni-adaptive-20.sgrid here: see $here/README.md" >&2; exit 2; }
status=0
for scene in "${scenes[@]}"; do
    state="$(mktemp -d "${TMPDIR:-/tmp}/sparsecast-mni.XXXXXX")"
    sed -e "s|^dataset = \"mni-adaptive-20.sgrid\"|dataset = \"$PWD/mni-adaptive-20.sgrid\"|" \
        -e "s/^width = .*/width = $size/" -e "s/^height = .*/height = $size/" "$scene" >"$state/scene.toml"
    start=$(date +%s.%N)
    "$bin/render-node" render --scene "$state/scene.toml" --force -o "$state/offline.exr" >/dev/null
    "$bin/render-node" render --scene "$state/scene.toml" --force -o "$state/offline.png" | tail -1 | cut -c1-160
    offline=$(echo "$(date +%s.%N) - $start" | bc)
    timeout -k 5 900 mpirun -n 1 "$bin/relay" --state-dir "$state" --scene "$state/scene.toml" : -n 2 "$bin/render-node" >"$state/job.log" 2>&1 &
    job=$!
    trap 'kill -TERM "$(cat "$state/relay.pid" 2>/dev/null)" 2>/dev/null; kill "$job" 2>/dev/null' EXIT
    # The relay listens once rank 1 has built the grid and its local tables
    # (tens of seconds for 2 M points).
    for _ in $(seq 3000); do [ -f "$state/endpoint" ] && break; sleep 0.1; done
    start=$(date +%s.%N)
    "$bin/viewer" --headless --connect "$(cat "$state/endpoint")" --token-file "$state/token" --float \
        --timeout 900 -o "$state/streamed.exr" -o "$state/streamed.png" | tail -1
    streamed=$(echo "$(date +%s.%N) - $start" | bc)
    kill -TERM "$(cat "$state/relay.pid")"
    wait "$job" || true
    trap - EXIT
    name="$(basename "$scene") at ${size}x$size"
    if cmp -s "$state/offline.exr" "$state/streamed.exr" && cmp -s "$state/offline.png" "$state/streamed.png"; then
        echo "$name: streamed frame byte-identical to render-node render (EXR floats and PNG); offline (both files) ${offline} s, streamed ${streamed} s"
        rm -rf "$state"
    else
        echo "$name: the streamed frame DIFFERS from render-node render; files kept in $state" >&2
        status=1
    fi
done
exit $status
