#!/usr/bin/env bash
# Every GPU measurement in one call (the lent machine is held briefly): throughput from 1e4 to
# 1e7 spheres and a per-kernel profile at 1e6, for each link kernel in $KERNELS. JSON under $OUT.
set -euo pipefail
out=${OUT:-.}
for k in ${KERNELS:-per_sphere per_link_gather}; do
  python3 -m benchmarks.throughput --device cuda --link-kernel $k --sizes ${SIZES:-10000 100000 1000000 4000000 10000000} \
    --steps 500 --profile 1000000 --json "$out/gpu_throughput_$k.json" 2>&1 | grep -v '^Module'
done
