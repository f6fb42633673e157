"""Imported first by every benchmark that uses dem_warp: this checkout's package before an installed copy.

``python3 benchmarks/X.py`` puts ``benchmarks/`` first on ``sys.path``, not the checkout's root,
so a package installed with ``pip install .`` (the README's set-up command copies it) would be
the one measured, whatever the checkout holds since."""
import sys
from pathlib import Path

ROOT = str(Path(__file__).resolve().parents[1])
if ROOT not in sys.path[:1]:
    sys.path.insert(0, ROOT)
