#!/usr/bin/env bash
# The batch benchmarks of HISTORY.md ("Many specimens on one GPU") in one GPU call:
#   OUT=dir WORK=dir [SIZES="1 4 16 64 256"] [STEPS=1500] [PARTS="batch matrix"] bash benchmarks/gpu/batch_gpu.sh
# WORK holds the thesis cubes (thesis.py build; thesis.py one-phase on a host without gmsh).
# Beyond numpy, warp-lang and h5py, `batch` needs nothing; `matrix`, `identify`, `fine` and `pareto`
# need scipy (the specimen check, the packing, the identification); runs that write result folders
# need meshio with rich too (crack files).
# Parts, each within its own time limit (T_BATCH, T_MATRIX, T_IDENTIFY, T_FINE seconds):
#   batch     benchmarks/batch.py: B coarse cubes against one alone and B one after another, then
#             B = 64 with read ahead off (T_BATCH_OFF);
#   matrix    the coarse thesis matrix in batches (thesis.py run --batch), packed in OUT;
#   identify  the concrete's identification with batched trial runs (thesis.py identify-concrete --batch);
#   fine      the fine thesis matrix in batches, packed in OUT (finished tests only, if cut);
#   pareto    the speed-accuracy grids (pareto.py --specimen) of tension and compression on the
#             coarse and the fine cubes (SPECS="coarse fine"), each against its own float64 reference.
set -uo pipefail
out=$(cd "${OUT:-.}" && pwd); work=$(cd "${WORK:-runs/thesis}" && pwd)
quiet() { grep -v -e '^Module' -e 'CUDA warning' -e 'QuasiStaticWarning' -e 'self.check_rate()'; }
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
for part in ${PARTS:-batch matrix}; do
  t=$SECONDS
  case $part in
    batch) timeout "${T_BATCH:-200}" python3 -m benchmarks.batch --specimen "$work/specimen_coarse_one_phase.h5" \
             --sizes ${SIZES:-1 4 16 64 256} --steps "${STEPS:-1500}" --device cuda --parts \
             --json "$out/batch_coarse.json" 2>&1 | quiet
           # the same B = 64 with each scene's host check waiting on its own (read ahead off)
           timeout "${T_BATCH_OFF:-60}" python3 -m benchmarks.batch --specimen "$work/specimen_coarse_one_phase.h5" \
             --sizes 64 --steps "${STEPS:-1500}" --device cuda --read-ahead off \
             --json "$out/batch_coarse_no_read_ahead.json" 2>&1 | quiet ;;
    matrix) timeout "${T_MATRIX:-280}" python3 -m benchmarks.studies.thesis run --out "$work" --size coarse --batch \
              --device cuda 2>&1 | quiet | tee "$out/matrix_coarse.log"
            (cd "$work" && tar czf "$out/matrix_coarse.tgz" --exclude='specimen*' --exclude='checkpoint.h5' coarse) ;;
    identify) timeout "${T_IDENTIFY:-320}" python3 -m benchmarks.studies.thesis identify-concrete --out "$work" --batch \
                --device cuda --json "$out/identified_concrete_gpu.json" 2>&1 | quiet | tee "$out/identify.log" ;;
    fine) timeout "${T_FINE:-500}" python3 -m benchmarks.studies.thesis run --out "$work" --size fine --batch \
            --device cuda 2>&1 | quiet | tee "$out/matrix_fine.log"
          (cd "$work" && tar czf "$out/matrix_fine.tgz" --exclude='specimen*' --exclude='checkpoint.h5' fine) ;;
    pareto) for size in ${SPECS:-coarse fine}; do for test in tension compression; do
              timeout "${T_PARETO:-150}" python3 -m benchmarks.studies.pareto --specimen "$work/specimen_${size}_one_phase.h5" \
                --scene "$test" --device cuda --json "$out/pareto_${test}_${size}.json" 2>&1 | quiet
            done; done ;;
  esac
  echo "$part: $((SECONDS - t)) s"
done
