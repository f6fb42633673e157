#!/usr/bin/env bash
# The fields on a GPU, results under $OUT:  OUT=dir bash benchmarks/gpu/fields_gpu.sh
# The GPU tests (tests/test_gpu.py: CUDA against the CPU, the Love-Weber identity on CUDA and its
# per-sphere stresses against the CPU run's), then the cost of the fields against one step on the
# throughput scene (benchmarks/fields.py) at 1e5 and 1e6 spheres.
set -uo pipefail
out=$(cd "${OUT:-.}" && pwd)
timeout 300 python3 -m pytest -q -s -p no:cacheprovider -o addopts="" -m gpu tests/test_gpu.py 2>&1 \
  | grep -v '^Module' | tee "$out/test_gpu.txt" | tail -14
timeout 240 python3 -m benchmarks.fields --device cuda --sizes 100000 1000000 --record "$out/fields.jsonl" 2>&1 \
  | grep -v '^Module' | tee "$out/fields.txt"
