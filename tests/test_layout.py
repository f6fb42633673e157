"""A checkout runs its own code: ``dem_warp.kernels`` is the ``kernels/`` folder beside the
``dem_warp/`` that was imported, whatever else is installed (an editable install of another
checkout maps the name to that checkout's folder), and a benchmark script measures the checkout it
sits in, not a copy installed from it earlier."""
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
    code = "import dem_warp, dem_warp.kernels.reductions as d; print(dem_warp.__file__); print(d.__file__)"
    env = {**os.environ, "PYTHONPATH": str(other)}
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    package, kernels = (Path(line).resolve() for line in out.stdout.split())
    assert package == (other / "dem_warp" / "__init__.py").resolve()
    assert kernels == (other / "kernels" / "reductions.py").resolve()


def test_a_benchmark_imports_its_checkout_before_an_installed_copy(tmp_path):
    """``python -m benchmarks.X`` from the checkout's root puts the root first on sys.path, so a
    ``dem_warp`` installed by ``pip install .`` (here: a stale one on PYTHONPATH) does not shadow
    the checkout: every case and study runs the code beside it."""
    stale = tmp_path / "site" / "dem_warp"
    stale.mkdir(parents=True)
    (stale / "__init__.py").write_text("raise ImportError('the installed copy, not the checkout')\n")
    env = {**os.environ, "PYTHONPATH": str(tmp_path / "site")}
    modules = sorted(f"benchmarks.{p.stem}" for p in (ROOT / "benchmarks").glob("*.py") if p.stem != "__init__")
    modules += sorted(f"benchmarks.studies.{p.stem}" for p in (ROOT / "benchmarks" / "studies").glob("*.py")
                      if p.stem not in ("__init__", "yade_cpm"))      # yade_cpm runs inside YADE
    assert len(modules) >= 15
    code = ("import importlib, sys, dem_warp; [importlib.import_module(m) for m in sys.argv[1:]]; "
            "print(dem_warp.__file__)")
    out = subprocess.run([sys.executable, "-c", code, *modules], cwd=ROOT, env=env, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    assert Path(out.stdout.split()[-1]).resolve() == (ROOT / "dem_warp" / "__init__.py").resolve()
    for name in ("benchmarks.studies.pareto", "benchmarks.studies.thesis", "benchmarks.throughput"):
        out = subprocess.run([sys.executable, "-m", name, "--help"], cwd=ROOT, env=env, capture_output=True, text=True,
                             timeout=300)
        assert out.returncode == 0, out.stderr
