"""What a user runs: the command, jobs, batches, sweeps, identification.

What a user runs: the dem-warp command, a scene's job and its files, batches of scenes on one
device, sweeps, identification, and the generated reference page. May import every layer.
"""
