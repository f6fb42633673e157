#!/usr/bin/env bash
# The thesis matrix on a GPU, one test at a time within a time budget, longest last:
#   OUT=dir BUDGET=570 SIZE=fine bash benchmarks/thesis_gpu.sh "concrete|triaxial 50 MPa" "mortar|triaxial 60 MPa" ...
# Specimens (thesis.py build) are read from $WORK; each finished test leaves the result folders
# packed in $OUT/thesis_<size>_<n>.tgz (specimen copies and checkpoints left out). A test cut by the
# budget keeps its checkpoint in $WORK and continues when run again.
set -uo pipefail
out=$(cd "${OUT:-.}" && pwd); work=${WORK:-runs/thesis}; budget=${BUDGET:-570}; size=${SIZE:-fine}; tag=${TAG:-$size}
t0=$SECONDS; n=0
for job in "$@"; do
  left=$((budget - (SECONDS - t0)))
  [ "$left" -lt 40 ] && { echo "budget spent before: $job"; break; }
  timeout "$left" python3 benchmarks/thesis.py run --out "$work" --size "$size" --only "${job%%|*}" \
    --select "${job#*|}" --device cuda --workers 1 --checkpoint-every 20 2>&1 | grep -v '^Module'
  n=$((n + 1))
  (cd "$(dirname "$work")" && tar czf "$out/thesis_${tag}_$n.tgz" --exclude='specimen*' --exclude='checkpoint.h5' \
    "$(basename "$work")")
done
