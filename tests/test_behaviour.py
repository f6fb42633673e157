"""The code's behaviour, pinned through its whole path: the reference scenes of reference_runs.py
(compression, tension, box and cylinder triaxials, hydrostatic compaction, a concrete with
aggregates and pores; each alone, five of them in batches with places refilled, one killed and
resumed) write the result files that the code of commit 4ab068f wrote for them
(tests/data/behaviour_reference.npz), every dataset bit for bit on the CPU."""
import warnings
from pathlib import Path

import numpy as np
import pytest

from reference_runs import run_all

REFERENCE = Path(__file__).parent / "data" / "behaviour_reference.npz"


@pytest.mark.slow
def test_the_reference_scenes_alone_batched_and_resumed_write_the_reference_files_bit_for_bit(tmp_path):
    ref = np.load(REFERENCE)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        got = run_all(tmp_path)
    assert sorted(got) == sorted(ref.files)
    differ = [k for k in ref.files if not np.array_equal(got[k], ref[k])]
    assert not differ, differ[:20]
    # the three ways of running give one answer
    for k in ref.files:
        how, rest = k.split("/", 1)
        if how != "alone":
            assert np.array_equal(ref[k], ref[f"alone/{rest}"]), k
