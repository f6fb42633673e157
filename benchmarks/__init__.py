"""Speed cases on one harness, and studies of the model.

Speed cases and studies. Run them from the checkout's root as modules, so that the checkout's
dem_warp is the one measured: ``python -m benchmarks.<case>`` for the speed cases (throughput,
scenes, batch, reads, protocols, sweep: one shared harness, benchmarks.harness; their records in
results/speed, their latest tables in RESULTS.md) and ``python -m benchmarks.studies.<study>`` for
the studies of the model (the thesis campaign, the interface, the speed-accuracy charts...).
"""
