#!/bin/sh
# The stop-anywhere sweep (docs/FAULTS.md §2, "Halting, measured"): 1000 variants, 500 of an
# out-of-range sonar and 500 of a silent one, each with its own payload (1-500 kg), fault start
# (from the request at 0.5 s to the robot's return HOME) and fault duration (3.5-20 s).
# The silent base has seed 501, so its variants (seeds 501-1000) draw other values than the
# out-of-range ones (seeds 1-500).
# Usage: scenarios/catalog/sweeps/stop-anywhere.sh [CARGOTWIN] [OUT_DIR] [RUNS_PER_KIND] [-jN]
# The two base scenarios are in this folder, so they are catalog scenarios too: each runs once as it
# is (a CTest test, its state hash pinned in tests/golden/catalog-hashes.txt); this script varies them.
set -e
here=$(dirname "$0")
bin=${1:-build/cargotwin}
out=${2:-build/sweep-stop-anywhere}
runs=${3:-500}
jobs=${4:--j2}
# HOME_S: the simulated time at which the robot is back HOME without a fault, at 500 kg (the
# slowest payload: movedProduct at 41.33 s, measured with `cargotwin run` on this folder's
# out-of-range base at 500 kg with the fault moved after the day)
HOME_S=${HOME_S:-41.5}
status=0
for kind in out-of-range silent; do
  "$bin" sweep "$here/stop-anywhere-$kind.json" --runs "$runs" "$jobs" --out "$out/$kind" \
    --vary /timeline/2/at=0.5:"$HOME_S" --vary /timeline/2/duration_s=3.5:20 \
    --vary /products/0/weight,/expect/4/final/load_kg=1:500 || status=1
done
exit $status
