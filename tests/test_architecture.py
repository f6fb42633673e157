"""The shape of the code holds (docs/DESIGN.md, "The house"): layers that import only downwards, no
import circle (function-local imports included), no reach into another object's private members,
no type tests on loading devices, and a stepper that only steps."""
import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# a module may import its own layer's modules and those of the layers below; specimen and loading
# are two sides of one floor and import neither of each other
LAYERS = {"fileio": 0, "scene": 0, "kernels": 1, "core": 2, "specimen": 3, "loading": 3, "output": 4, "apps": 5}
SIDES = {"specimen": "specimen", "loading": "loading"}


def modules() -> dict[str, Path]:
    found = {}
    for folder, prefix in ((ROOT / "dem_warp", "dem_warp"), (ROOT / "kernels", "dem_warp.kernels")):
        for path in folder.rglob("*.py"):
            parts = list(path.relative_to(folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[".".join([prefix, *parts])] = path
    return found


MODULES = modules()


def imports_of(name: str) -> set[str]:
    """The dem_warp modules a module imports, at its top or inside functions."""
    path = MODULES[name]
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")
                anchor = anchor[:len(anchor) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            targets = [base] + [f"{base}.{a.name}" for a in node.names]
        else:
            continue
        out |= {t for t in targets if t in MODULES and t != name}
    return out


GRAPH = {name: imports_of(name) for name in MODULES}


def layer_of(name: str):
    parts = name.split(".")
    if len(parts) == 1:
        return None                       # the package's facade
    return parts[1]


def test_every_module_imports_only_its_own_layer_and_those_below():
    wrong = []
    for name, targets in GRAPH.items():
        mine = layer_of(name)
        if mine is None:
            continue                      # the facade names every layer (lazily: dem_warp.__getattr__)
        for target in targets:
            theirs = layer_of(target)
            if theirs is None:            # the facade, which only the apps use
                if mine != "apps":
                    wrong.append(f"{name} -> {target}")
            elif theirs != mine and LAYERS[theirs] >= LAYERS[mine]:
                wrong.append(f"{name} -> {target}")
    assert not wrong, wrong


def test_the_import_graph_has_no_circle():
    index, low, stack, on, circles = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in GRAPH[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            part = []
            while True:
                w = stack.pop()
                on.discard(w)
                part.append(w)
                if w == v:
                    break
            if len(part) > 1:
                circles.append(sorted(part))
    for v in GRAPH:
        if v not in index:
            visit(v)
    assert not circles, circles


def python_files():
    for folder in ("dem_warp", "kernels", "benchmarks", "tests"):
        yield from (ROOT / folder).rglob("*.py")


def test_no_code_reaches_into_another_objects_private_members():
    """``x._name`` only on ``self`` or ``cls``: what another object offers is its public members."""
    allowed = {"os._exit"}        # the standard library's documented exit without clean-up
    reaches = []
    for path in python_files():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
                owner = node.value
                if isinstance(owner, ast.Name) and owner.id in ("self", "cls"):
                    continue
                text = ast.unparse(node)
                if text not in allowed:
                    reaches.append(f"{path.relative_to(ROOT)}:{node.lineno} {text}")
    assert not reaches, reaches


def device_classes() -> set[str]:
    names = set()
    for path in (ROOT / "dem_warp" / "loading").glob("*.py"):
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.ClassDef) and any(
                    isinstance(b, ast.Name) and b.id == "LoadingDevice" for b in node.bases):
                names.add(node.name)
    return names


def test_loading_devices_are_used_through_their_contract_only():
    """No isinstance on a device class, no hasattr / getattr probing for a member of the contract:
    every member a caller uses is in LoadingDevice."""
    devices = device_classes() | {"LoadingDevice"}
    assert {"Walls", "GluedPlatens"} <= devices
    contract = contract_members()
    probes = []
    for path in python_files():
        for node in ast.walk(ast.parse(path.read_text())):
            if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)):
                continue
            if node.func.id == "isinstance" and len(node.args) == 2:
                kinds = node.args[1].elts if isinstance(node.args[1], ast.Tuple) else [node.args[1]]
                if any(isinstance(k, ast.Name) and k.id in devices for k in kinds):
                    probes.append(f"{path.relative_to(ROOT)}:{node.lineno} {ast.unparse(node)}")
            if node.func.id in ("hasattr", "getattr") and len(node.args) >= 2:
                what = node.args[1]
                if isinstance(what, ast.Constant) and what.value in contract:
                    probes.append(f"{path.relative_to(ROOT)}:{node.lineno} {ast.unparse(node)}")
    assert not probes, probes


def contract_members() -> set[str]:
    tree = ast.parse((ROOT / "dem_warp" / "loading" / "device.py").read_text())
    cls = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == "LoadingDevice")
    names = {n.name for n in cls.body if isinstance(n, ast.FunctionDef)}
    names |= {n.target.id for n in cls.body if isinstance(n, ast.AnnAssign)}
    return names


def test_the_stepper_only_steps():
    """The stepper records and launches steps; host checks, read-backs and the time step live
    beside it (core.readback, core.guard, core.time_step)."""
    text = (ROOT / "dem_warp" / "core" / "stepper.py").read_text()
    assert len(text.splitlines()) <= 300
    assert "numpy()" not in text and "synchronize" not in text
