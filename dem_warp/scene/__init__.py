"""What a user declares, in plain Python: parameters, materials, protocols, scenes.

What a user declares, in plain Python (no Warp): every parameter with its default, unit and
meaning (params), the materials, the protocols as data, the scene files and their validation,
and the built-in scenes. Imports nothing else of dem_warp.
"""
