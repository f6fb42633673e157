"""A checkout runs its own code: ``dem_warp.kernels`` is the ``kernels/`` folder beside the
``dem_warp/`` that was imported, whatever else is installed (an editable install of another
checkout maps the name to that checkout's folder)."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_a_second_checkout_imports_its_own_kernels(tmp_path):
    other = tmp_path / "checkout"
    for folder in ("dem_warp", "kernels"):
        shutil.copytree(ROOT / folder, other / folder, ignore=shutil.ignore_patterns("__pycache__"))
    code = "import dem_warp, dem_warp.kernels.diagnostics as d; print(dem_warp.__file__); print(d.__file__)"
    env = {**os.environ, "PYTHONPATH": str(other)}
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    package, kernels = (Path(line).resolve() for line in out.stdout.split())
    assert package == (other / "dem_warp" / "__init__.py").resolve()
    assert kernels == (other / "kernels" / "diagnostics.py").resolve()
