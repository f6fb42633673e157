"""The built-in demo scene: mortar (thesis Table 4) in simple compression on a thesis-like cube.

``dem-warp run`` with no scene runs it; :func:`demo_scene` gives the same scene to Python, and
``small=True`` a version that runs in seconds (tests).
"""
from __future__ import annotations

import tomllib
from importlib import resources

from dem_warp.scene.schema import scene_from_dict


def builtin_scenes() -> dict[str, str]:
    """The packaged scenes (``dem_warp/scenes/*.toml``), each with the first line of its comment."""
    out = {}
    for entry in sorted(resources.files("dem_warp.scene").joinpath("builtin").iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".toml"):
            first = next((line.lstrip("# ").strip() for line in entry.read_text().splitlines() if line.strip()), "")
            out[entry.name[:-5]] = first
    return out


def scene_text(name: str = "demo") -> str:
    """Text of a packaged scene (``dem_warp/scenes/NAME.toml``)."""
    return resources.files("dem_warp.scene").joinpath("builtin", f"{name}.toml").read_text()


def demo_scene(small: bool = False) -> tuple[dict, str]:
    """(validated scene, its text). ``small``: a 6 mm cube, a faster strain rate, early stop."""
    text = scene_text("demo")
    data = tomllib.loads(text)
    if small:
        data["specimen"].update(size=0.006, r_min=0.25e-3, r_max=0.75e-3)
        data["protocol"].update(strain_rate=20.0, max_strain=0.004)
        data["output"] = {"record_every": 200, "checkpoint_every": 5}
        text += "\n# small version: 6 mm cube, strain rate 20 /s, stop at 0.4 % strain\n"
    return scene_from_dict(data), text
