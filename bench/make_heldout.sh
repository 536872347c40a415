#!/usr/bin/env bash
# Held-out recordings for the accuracy and error-model benchmarks: the shared simulator
# (../shared/sim/mkdata.py, the generator of ../shared/datasets) with seeds the shared sets do not
# use. Every set bench/fit_uncertainty.py fits on or checks against, and every held-out figure of
# the README, comes from here; the same seeds give the same bytes.
#
#   bench/make_heldout.sh DIR [SHARED]    (SHARED: default ../shared beside the checkout)
#
# DIR/NAME-SEED holds NAME-000.raw ... and their .truth.json; a 16-bit folder has mode16 in its
# name (bench/accuracy.py replays those with --mode16). Needs python3 with numpy (the shared
# simulator's); about 10 s.
set -euo pipefail
if [ $# -lt 1 ] || [ "$1" = -h ] || [ "$1" = --help ]; then
    sed -n '2,11p' "$0" | sed 's/^# \{0,1\}//'
    exit 2
fi
out=$1
here=$(cd "$(dirname "$0")" && pwd)
shared=${2:-$here/../../shared}
mkdata=$shared/sim/mkdata.py
if [ ! -f "$mkdata" ]; then
    echo "make_heldout.sh: $mkdata not found (give the shared folder as the second argument)" >&2
    exit 1
fi
py=/usr/bin/python3
[ -x "$py" ] || py=python3

# make NAME PRESET SEED RECORDINGS [mkdata options]: 25 strokes per recording
make() {
    local name=$1 preset=$2 seed=$3 count=$4
    shift 4
    "$py" "$mkdata" "$out/$name-$seed" "$preset" "$seed" "$count" 25 --prefix "$name" "$@" >/dev/null
    echo "$out/$name-$seed: $count x 25 strokes"
}
faults=(--drop 0.02 --garbage 0.02)

# The small sets of the first error-model fit (issue 12), 50-100 strokes each.
make full full 9100 4
make full full 9600 4
make full full 9700 4
make faults full 9200 2 "${faults[@]}"
make faults full 9250 4 "${faults[@]}"
make faults full 9800 4 "${faults[@]}"
make replica replica 9300 2
make replica replica 9900 2
make mode16 replica 9400 2 --mode16
# Four large corpora, 200-300 strokes per set: A is fitted on, B is checked against, C was
# looked at only once, for the figures of the README. D was made after the boundary search's
# last change (the reference slice's bounded search, the margin) and checks it: nothing was ever
# tuned on it.
for base in 40000 50000 60000 70000; do
    make replica replica $base 12
    make full full $((base + 100)) 12
    make faults full $((base + 200)) 12 "${faults[@]}"
    make mode16 replica $((base + 300)) 8 --mode16
done
