"""What a run leaves: results, plots, cracks, pictures, checkpoints, folders.

What a run leaves: the result file and its CSV, plots, crack output, pictures, VTK, checkpoints,
the result folder (its files and lock) and progress bars. Imports core, loading, specimen, scene.
"""
