#!/usr/bin/env bash
# The thesis matrix on a GPU within a time budget, PARALLEL tests at a time (default 1), in the
# order given (longest first):
#   OUT=dir BUDGET=570 SIZE=fine [PARALLEL=8] [LAW=default|written] bash benchmarks/gpu/thesis_gpu.sh \
#       "concrete|triaxial 50 MPa" "mortar|triaxial 60 MPa" ...
# Specimens (thesis.py build) are read from $WORK. Each test runs in its own process and result
# root ($WORK/<size>_<n>, the specimens linked in), so tests of one material do not share a
# sweep table; a small specimen leaves the GPU idle between its launches, and parallel
# processes fill those gaps. Each finished test is packed in $OUT/thesis_<tag>_<n>.tgz
# (specimen copies and checkpoints left out); `thesis.py report --out` takes the unpacked roots.
# A test cut by the budget keeps its checkpoint in its root and continues when run again.
set -uo pipefail
out=$(cd "${OUT:-.}" && pwd); work=$(cd "${WORK:-runs/thesis}" && pwd); budget=${BUDGET:-570}
size=${SIZE:-fine}; tag=${TAG:-$size}; par=${PARALLEL:-1}; law=${LAW:-default}; t0=$SECONDS
one() {   # n, material, select, seconds left
  local root="$work/${tag}_$1" s=$SECONDS
  mkdir -p "$root" && ln -sf "$work"/specimen_"$size"_*.h5 "$root/"
  timeout "$4" python3 -m benchmarks.studies.thesis run --out "$root" --size "$size" --only "$2" --select "$3" \
    --law "$law" --device "${DEVICE:-cuda}" --workers 1 --checkpoint-every 20 2>&1 | grep -v -e '^Module' -e 'CUDA warning'
  local rc=${PIPESTATUS[0]}
  (cd "$work" && tar czf "$out/thesis_${tag}_$1.tgz" --exclude='specimen*' --exclude='checkpoint.h5' "${tag}_$1")
  echo "job $1 ($2, $3): rc $rc, $((SECONDS - s)) s"
}
n=0
for job in "$@"; do
  while [ "$(jobs -rp | wc -l)" -ge "$par" ]; do wait -n; done
  left=$((budget - (SECONDS - t0)))
  [ "$left" -lt 40 ] && { echo "budget spent before: $job"; n=$((n + 1)); continue; }
  one "$n" "${job%%|*}" "${job#*|}" "$left" &
  n=$((n + 1))
done
wait
echo "elapsed $((SECONDS - t0)) s"
