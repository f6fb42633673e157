#!/usr/bin/env bash
# The GPU checks of the code in one go, each under its own time limit, results under $OUT:
#   OUT=dir TILE=specimen_fine_one_phase.h5 [SKINS="1.0"] [KERNELS="per_sphere per_link_gather"] [BASE=tree] \
#     bash benchmarks/gpu_checks.sh
# First CUDA against the CPU in both precisions for each link kernel, a gathered run repeated bit
# for bit (tests/test_gpu.py) and the block reductions against numpy (tests/test_reductions.py).
# Then, on tiled copies of TILE (give an absolute path): the post-peak step at 1.5M spheres split
# into its parts, for each link kernel and skin, tension at 1.5M and 3.6M, compression at 3.6M;
# last BASE, an older tree (git archive <commit> dem_warp kernels benchmarks/gpu_scenes.py
# benchmarks/throughput.py, unpacked), runs the post-peak scene at 1.5M on the same GPU.
set -uo pipefail
out=$(cd "${OUT:-.}" && pwd); tile=${TILE:?TILE: a specimen file (.h5) or .npz cube to tile}
skins=${SKINS:-1.0}; kernels=${KERNELS:-per_sphere per_link_gather}
scenes() {   # time limit (s), json file, then gpu_scenes.py arguments
  local limit=$1 json=$2; shift 2
  timeout "$limit" python3 benchmarks/gpu_scenes.py --tile "$tile" --steps 500 --link-kernel $kernels \
    --json "$out/$json" "$@" 2>&1 | grep -v '^Module'
}
timeout 200 python3 -m pytest -q -s -p no:cacheprovider tests/test_gpu.py tests/test_reductions.py 2>&1 | grep -v '^Module' \
  | tee "$out/test_gpu.txt" | tail -10
scenes 150 compression_1m.json --sizes 1000000 --scenes compression --skin $skins
scenes 250 tension.json --sizes 1000000 3600000 --scenes tension
scenes 150 compression_3m.json --sizes 3600000 --scenes compression --skin $skins
if [ -n "${BASE:-}" ]; then
  (cd "$BASE" && PYTHONPATH="$PWD:${PYTHONPATH:-}" timeout 100 python3 benchmarks/gpu_scenes.py --tile "$tile" \
     --sizes 1000000 --scenes compression --steps 500 --skin $skins --json "$out/base_compression_1m.json" 2>&1 \
     | grep -v '^Module')
fi
