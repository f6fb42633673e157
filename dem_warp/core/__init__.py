"""The simulation core: Model, State, Stepper and the work between chunks.

The simulation core: the static Model (SoA arrays of spheres, links and laws), the time-varying
State, the Stepper that launches steps, and what runs between chunks of steps (host read-backs,
the divergence guard, the contact rows, the critical time step). Imports kernels and scene, never
the layers above (loading, specimen, output, apps).
"""
