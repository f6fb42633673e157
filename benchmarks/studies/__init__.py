"""Studies of the model: the thesis campaign and what it left open.

Studies of the model: the thesis campaign (thesis.py), its interface and pore readings, the
sensitivity of the peaks, the speed-accuracy charts and stability maps, the physics switches, the
packings, and the comparison with YADE. Each writes its tables and figures under
benchmarks/results; docs/THESIS.md and benchmarks/HISTORY.md hold what they found.
"""
