#!/usr/bin/env bash
# The fidelity runs of docs/THESIS.md on a GPU within one call's BUDGET (s), tables under $OUT:
#   OUT=dir DATA="dir ..." BUDGET=560 [BASE=tree] [DEVICE=cuda] bash benchmarks/gpu/fidelity_gpu.sh "SIZE|READINGS|MATERIALS|TESTS" ...
# DATA: folders holding specimen_SIZE_concrete.h5[.xz] (thesis.py build; xz to fit a transfer);
# the one-phase specimens are derived from them (same packing). Each job is one
# `thesis.py variants` call, e.g. "large|identified|mortar,concrete|tension,compression"; its
# rows land in $OUT/variants_SIZE.json as each test ends (a cut job keeps the finished rows).
# BASE, an older tree (git archive <commit> dem_warp kernels benchmarks, unpacked): with 150 s
# left after the jobs, the 1M-sphere compression step of both trees on the same GPU (gpu_scenes.py).
set -uo pipefail
out=$(cd "${OUT:-.}" && pwd); budget=${BUDGET:-560}; work=/tmp/gpudata; t0=$SECONDS
mkdir -p "$work"
for d in ${DATA:-.gpudata}; do
  for f in "$d"/*.h5.xz; do [ -e "$f" ] && xz -dc "$f" > "$work/$(basename "${f%.xz}")"; done
  for f in "$d"/*.h5; do [ -e "$f" ] && cp "$f" "$work/"; done
done
python3 -m benchmarks.studies.thesis one-phase --out "$work"
left() { echo $((budget - (SECONDS - t0))); }
for job in "$@"; do
  IFS='|' read -r size readings materials tests <<< "$job"
  l=$(left); [ "$l" -gt 30 ] || { echo "budget spent before: $job"; continue; }
  PYTHONUNBUFFERED=1 timeout "$l" python3 -m benchmarks.studies.thesis variants --out "$work" --size "$size" \
    --variants "$readings" --only "$materials" --tests "$tests" --device "${DEVICE:-cuda}" --json "$out/variants_$size.json" 2>&1 \
    | grep -v -e '^Module' -e 'CUDA warning'
done
if [ -n "${BASE:-}" ] && [ "$(left)" -gt 150 ]; then
  tile=$(ls "$work"/specimen_fine_one_phase.h5 "$work"/specimen_large_one_phase.h5 2>/dev/null | head -1)
  for tree in "$PWD" "$BASE"; do
    tag=$( [ "$tree" = "$PWD" ] && echo head || echo base )
    (cd "$tree" && PYTHONPATH="$tree:${PYTHONPATH:-}" timeout 120 python3 -m benchmarks.scenes --tile "$tile" \
       --sizes 1000000 --scenes compression --steps 500 --json "$out/step_1m_$tag.json" 2>&1 | grep -v '^Module')
  done
fi
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
echo "elapsed $((SECONDS - t0)) s"
