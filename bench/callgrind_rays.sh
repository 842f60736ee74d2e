# callgrind_rays.sh: the common start of the callgrind scripts
# (kernel_profile.sh, sim_cycles.sh), sourced after `set -euo pipefail` with
# `here` set to the repository root and the script's arguments SCENE SET
# [isect trace options].  Sets BIN, RAYS, SCN (overridable from the
# environment), sc, set, tmp (removed on exit), tmp/sub.rays (50 000 rays
# evenly spaced through RAYS/SCENE/SET.rays, bench/subsample_rays.py),
# nrays, and occ (--occluded for the shadow set); shifts the two arguments
# off, leaving the trace options in "$@".
BIN=${BIN:-$here/build/bin}
RAYS=${RAYS:-/tmp/rays}
SCN=${SCN:-$here/../shared/scenes}
[ $# -ge 2 ] || { echo "usage: $0 SCENE SET [isect trace options]" >&2; exit 2; }
sc=$1 set=$2
shift 2
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
python3 "$here/bench/subsample_rays.py" "$RAYS/$sc/$set.rays" "$tmp/sub.rays"
nrays=$(( $(stat -c %s "$tmp/sub.rays") / 32 ))
occ=""
if [ "$set" = shadow ]; then occ=--occluded; fi
