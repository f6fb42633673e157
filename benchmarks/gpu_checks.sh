#!/usr/bin/env bash
# The GPU checks of the code in one go, each under its own time limit, results under $OUT:
#   OUT=dir TILE=specimen_fine_one_phase.h5 [SKINS="0.2 1.0"] [BASE=tree] bash benchmarks/gpu_checks.sh
# BASE: an older tree (git archive <commit> dem_warp kernels benchmarks/gpu_scenes.py
# benchmarks/throughput.py, unpacked) whose post-peak
# step runs first, on the same GPU, to compare with (give TILE as an absolute path then).
# CUDA against the CPU in both precisions (tests/test_gpu.py, its measured differences printed) and the
# block reductions against numpy (tests/test_reductions.py),
# then the post-peak step at 1M spheres split into its parts for three Verlet skins, and
# tension at 1M and 3.6M, compression at 3.6M with two skins.
set -uo pipefail
out=$(cd "${OUT:-.}" && pwd); tile=${TILE:?TILE: a specimen file (.h5) or .npz cube to tile}
if [ -n "${BASE:-}" ]; then
  (cd "$BASE" && PYTHONPATH="$PWD:${PYTHONPATH:-}" timeout 120 python3 benchmarks/gpu_scenes.py --tile "$tile" \
     --sizes 1000000 --scenes compression --steps 500 --skin ${SKINS:-0.2 1.0} --json "$out/base_skin.json" 2>&1 \
     | grep -v '^Module')
fi
timeout 200 python3 -m pytest -q -s -p no:cacheprovider tests/test_gpu.py tests/test_reductions.py 2>&1 | grep -v '^Module' \
  | tee "$out/test_gpu.txt" | tail -8
timeout 300 python3 benchmarks/gpu_scenes.py --tile "$tile" --sizes 1000000 --scenes compression --steps 500 \
  --skin ${SKINS:-0.2 0.5 1.0} --json "$out/gpu_scenes_skin.json" 2>&1 | grep -v '^Module'
timeout 150 python3 benchmarks/gpu_scenes.py --tile "$tile" --sizes 1000000 3600000 --scenes tension --steps 500 \
  --json "$out/gpu_scenes_tension.json" 2>&1 | grep -v '^Module'
timeout 200 python3 benchmarks/gpu_scenes.py --tile "$tile" --sizes 3600000 --scenes compression --steps 500 \
  --skin 0.2 1.0 --json "$out/gpu_scenes_skin_3m.json" 2>&1 | grep -v '^Module'
