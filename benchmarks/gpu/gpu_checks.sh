#!/usr/bin/env bash
# The GPU checks of the code in one go, each under its own time limit, results under $OUT:
#   OUT=dir TILE=specimen_fine_one_phase.h5 [SKINS="1.0"] [KERNELS="per_sphere per_link_gather"] [BASE=tree] \
#     bash benchmarks/gpu/gpu_checks.sh
# First the GPU tests: CUDA against the CPU in both precisions for each link kernel, gathered runs
# repeated bit for bit, the 'auto' kernel (tests/test_gpu.py), the block reductions against numpy
# (tests/test_reductions.py). Then, on tiled copies of TILE (give an absolute path): both scenes
# at 1.5M spheres for each link kernel in KERNELS (each step split into its parts and kernels),
# both at 3.6M with the default kernel, then the scale from 5e4 to 1.2e7 spheres with it; last
# BASE, an older tree (git archive <commit> dem_warp kernels benchmarks/scenes.py
# benchmarks/throughput.py, unpacked), runs the post-peak scene at 1.5M on the same GPU.
set -uo pipefail
out=$(cd "${OUT:-.}" && pwd); tile=${TILE:?TILE: a specimen file (.h5) or .npz cube to tile}
skins=${SKINS:-1.0}; kernels=${KERNELS:-per_sphere per_link_gather}
scenes() {   # time limit (s), json file, then gpu_scenes.py arguments
  local limit=$1 json=$2; shift 2
  timeout "$limit" python3 -m benchmarks.scenes --tile "$tile" --steps 500 --json "$out/$json" "$@" 2>&1 \
    | grep -v '^Module'
}
timeout 150 python3 -m pytest -q -s -p no:cacheprovider -o addopts="" -m gpu tests/test_gpu.py tests/test_reductions.py 2>&1 \
  | grep -v '^Module' | tee "$out/test_gpu.txt" | tail -14
scenes 150 scenes_1m.json --sizes 1000000 --scenes compression tension --skin $skins --link-kernel $kernels
scenes 120 scenes_3m.json --sizes 3600000 --scenes tension compression --skin $skins
scenes 300 scale.json --sizes 50000 400000 12000000 --scenes tension compression --skin $skins
if [ -n "${BASE:-}" ]; then
  (cd "$BASE" && PYTHONPATH="$PWD:${PYTHONPATH:-}" timeout 100 python3 -m benchmarks.scenes --tile "$tile" \
     --sizes 1000000 --scenes compression --steps 500 --skin $skins --json "$out/base_compression_1m.json" 2>&1 \
     | grep -v '^Module')
fi
