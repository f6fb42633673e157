#!/usr/bin/env bash
# The variant matrix of `thesis.py variants` (MODEL.md §9) on a GPU within a time budget.
# Specimens come from DATA (thesis.py build's files); the tables are kept in /tmp/fid between
# calls on one warm machine (rows already there are not run again) and copied to OUT.
#   OUT=out DATA=.gpudata BUDGET=540 SIZES="coarse fine" VARIANTS=written,scaled \
#       bash benchmarks/thesis_variants_gpu.sh [extra thesis.py variants options]
set -u
OUT=${OUT:-out}; DATA=${DATA:-.gpudata}; BUDGET=${BUDGET:-540}
SIZES=${SIZES:-coarse}; VARIANTS=${VARIANTS:-written}
start=$(date +%s)
mkdir -p /tmp/fid "$OUT"
for f in "$DATA"/*; do [ -e "/tmp/fid/$(basename "$f")" ] || cp "$f" /tmp/fid/; done
for size in $SIZES; do
  left=$(( BUDGET - ($(date +%s) - start) ))
  [ "$left" -gt 20 ] || break
  PYTHONUNBUFFERED=1 timeout "$left" python3 benchmarks/thesis.py variants --out /tmp/fid --size "$size" \
    --variants "$VARIANTS" --device cuda "$@" 2>&1 | grep -v "CUDA warning"
done
cp /tmp/fid/variants_*.json "$OUT"/ 2>/dev/null
echo "elapsed $(( $(date +%s) - start )) s"
