"""Numerical specimens: mesh, Jerier packing, phases, files, conversion.

Numerical specimens: gmsh meshes, the Jerier packing, mesostructures (phases of spheres), the
specimen file, conversion from and to other DEM codes, and the concrete model of a specimen
(MODEL.md §2). Imports core and scene.
"""
