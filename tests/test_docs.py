"""The documentation tells the truth: the generated reference is the code's, the README's quick
start runs as written, and reading a scene imports no Warp."""
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from dem_warp.apps.reference import reference_markdown
from dem_warp.scene.schema import SCHEMA, scene_from_dict

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def test_reference_page_is_the_generated_one():
    """docs/REFERENCE.md holds every scene key with the default, unit and meaning declared in the
    code; regenerate it with ``python -m dem_warp.apps.reference docs/REFERENCE.md``."""
    assert (ROOT / "docs" / "REFERENCE.md").read_text() == reference_markdown()
    page = reference_markdown()
    for section, keys in SCHEMA.items():
        for key in keys:
            assert f"| `[{section}]` | `{key}` |" in page


def test_readme_states_no_default_that_the_schema_contradicts():
    """Defaults live in docs/REFERENCE.md only: the README names none of the solver's."""
    for key in ("contact_capacity", "link_kernel", "safety_factor", "damping"):
        assert not re.search(rf"`{key}`\s*\(", README), key


def code_blocks(lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", README, flags=re.S)


def python_block(word: str) -> str:
    """The README's Python block that holds ``word``: the step-by-step run (build_specimen) or the
    result object's lines (open_result)."""
    (code,) = [c for c in code_blocks("python") if word in c]
    return code


def test_readme_scene_is_valid():
    (scene,) = code_blocks("toml")
    s = scene_from_dict(tomllib.loads(scene))
    assert s["protocol"]["kind"] == "uniaxial_tension" and s["output"]["snapshot_every"] == 10


@pytest.mark.slow
def test_readme_python_quick_start_runs(tmp_path):
    code = python_block("build_specimen")
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr
    peak = float(out.stdout.split()[-2])
    assert 5.0 < peak < 40.0        # MPa: the tension peak of the thesis' mortar, whatever the reading


@pytest.mark.slow
def test_the_readme_python_lines_and_the_command_line_give_the_same_numbers(tmp_path):
    """The quick start's scene run by `dem-warp run` and its Python lines give one peak, to the bit:
    the Python constructors' defaults are the scene keys' (issue of one declaration); the result
    object's lines run on the command line's folder and read the same peak."""
    code = python_block("build_specimen")
    (scene,) = code_blocks("toml")
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr
    python_peak = float(out.stdout.split()[-2])
    (tmp_path / "tension.toml").write_text(scene)
    cli = subprocess.run([sys.executable, "-m", "dem_warp.apps.cli", "run", "tension.toml", "--out", "tension",
                          "--quiet"], cwd=tmp_path, capture_output=True, text=True, timeout=900)
    assert cli.returncode == 0, cli.stderr
    from dem_warp.output.results import read_result
    result = read_result(tmp_path / "tension" / "result.h5")
    assert python_peak == -result["summary"]["peak_axial_stress"] / 1e6
    assert 5.0 < python_peak < 40.0
    lines = python_block("open_result") + "\nprint(-result.summary['peak_axial_stress'] / 1e6, len(result.links))"
    opened = subprocess.run([sys.executable, "-c", lines], cwd=tmp_path, capture_output=True, text=True, timeout=900)
    assert opened.returncode == 0, opened.stderr
    peak, links = opened.stdout.split()[-2:]
    assert float(peak) == python_peak and int(links) > 0
    assert (tmp_path / "tension" / "view_force_chains.png").exists()


def test_the_readme_file_map_is_the_generated_one():
    """README's file map lists every module with its docstring's summary line; regenerate it with
    ``python -m dem_warp.apps.reference --readme README.md``."""
    from dem_warp.apps.reference import readme_with_map
    assert README == readme_with_map(README)


def test_reading_a_scene_imports_no_warp():
    code = ("import sys, dem_warp.scene.schema as s, dem_warp.scene.protocol; s.scene_from_dict({}); "
            "sys.exit(1 if 'warp' in sys.modules else 0)")
    assert subprocess.run([sys.executable, "-c", code], cwd=ROOT).returncode == 0


def test_the_results_page_is_the_generated_one():
    """benchmarks/RESULTS.md holds the latest record of every speed case and the list of the
    studies; regenerate it with ``python -m benchmarks.results_page``."""
    sys.path.insert(0, str(ROOT))
    try:
        from benchmarks.results_page import markdown
    finally:
        sys.path.remove(str(ROOT))
    assert (ROOT / "benchmarks" / "RESULTS.md").read_text() == markdown()
