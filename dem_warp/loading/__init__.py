"""Loading devices behind one contract, the Runner, the measurement.

Loading: the devices that load a specimen (walls, platens and membrane, glued platens) behind the
one LoadingDevice contract, the Runner that runs a protocol's phases on them, and the measurement of
stresses, strains, damage and energies (MODEL.md §6). Imports core, kernels and scene.
"""
