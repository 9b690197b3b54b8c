"""The library's layering: no module imports, directly or through others, a module that
imports it back, and no module imports one of a higher layer than its own (the layers that
``ARCHITECTURE.md`` draws), at import time or inside a function.  A name imported from a
package counts as an import of the module the package's ``__init__`` takes it from."""
from __future__ import annotations

import ast
from pathlib import Path

import pedphone_lib

ROOT = Path(pedphone_lib.__file__).parent


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(mod: str, path: Path, files: dict) -> list[tuple[str, str]]:
    """(target module or package, name) of each library name ``mod`` imports anywhere."""
    here = mod.split(".") if path.name == "__init__.py" else mod.split(".")[:-1]
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[:len(here) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            elif (node.module or "").split(".")[0] == "pedphone_lib":
                target = node.module
            else:
                continue
            out += [(target, alias.name) for alias in node.names]
        elif isinstance(node, ast.Import):
            out += [(a.name, "") for a in node.names if a.name.split(".")[0] == "pedphone_lib"]
    return out


def import_graph(root: Path = ROOT) -> dict[str, set[str]]:
    """Module -> library modules it imports anywhere in its body.  Packages' ``__init__``
    only gather names: importing a name from a package counts as importing the module its
    ``__init__`` takes that name from (a package itself is not a node)."""
    files = {module_name(p): p for p in root.rglob("*.py")}
    packages = {m for m, p in files.items() if p.name == "__init__.py"}
    # per package: name -> the module (or subpackage) its __init__ imports it from
    exported = {pkg: {name: (t if f"{t}.{name}" not in files else f"{t}.{name}")
                      for t, name in _imports(pkg, files[pkg], files)} for pkg in packages}

    def resolve(target: str, name: str, seen=()) -> str | None:
        full = f"{target}.{name}"
        if full in files and full not in packages:
            return full
        if full in packages:
            return None                 # a subpackage as a whole: its __init__ only
        if target in packages and target not in seen:
            src = exported[target].get(name)
            if src is None:
                return None
            if src in packages:
                return resolve(src, name, seen + (target,))
            return src if src in files else None
        return target if target in files and target not in packages else None

    graph = {}
    for mod, path in files.items():
        if mod in packages:
            continue
        deps = {resolve(t, name) for t, name in _imports(mod, path, files)}
        graph[mod] = {d for d in deps if d is not None and d != mod}
    return graph


# ARCHITECTURE.md's layers, lowest first: a module may import modules of its own layer or
# lower ones only.  A key names a package or module; a module takes the longest key that
# prefixes it (``hands.stage`` before ``hands``).
LAYERS = [
    ("constants", "profiles", "device", "keys", "io", "checkpoints", "paths", "display"),
    ("data", "metrics", "figures"),
    ("pose", "hands", "gaze", "baseline"),
    ("classify", "tracking"),
    ("realphoto", "tracking.stage", "hands.stage"),
    ("evaluate", "apply", "claims", "interpret", "exercises", "report"),
    ("runner", "student", "labpack", "labsettings", "install", "__main__"),
]


def layer_of(mod: str) -> tuple[int, str]:
    """(layer, key) of a library module (``pedphone_lib.x.y``)."""
    rel = mod.split(".", 1)[1] if "." in mod else ""
    best = None
    for k, keys in enumerate(LAYERS):
        for key in keys:
            if (rel == key or rel.startswith(key + ".")) and (best is None or len(key) > len(best[1])):
                best = (k, key)
    assert best is not None, f"{mod} is in no layer of tests/test_layout.py (and ARCHITECTURE.md)"
    return best


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_cycle_finder_finds_a_cycle():
    g = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert cycles(g) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_the_library_has_no_import_cycle():
    graph = import_graph()
    assert "pedphone_lib.pose.settings" in graph["pedphone_lib.pose.estimator"]
    assert cycles(graph) == []


def test_no_module_imports_a_higher_layer():
    graph = import_graph()
    # a name imported from a package is followed to its module
    assert "pedphone_lib.hands.esvm.ensemble" in graph["pedphone_lib.classify.pipeline"] or \
        "pedphone_lib.hands.esvm.ensemble" in graph["pedphone_lib.realphoto.pipeline"]
    upward = []
    for mod, deps in sorted(graph.items()):
        lm, km = layer_of(mod)
        for d in sorted(deps):
            ld, kd = layer_of(d)
            if ld > lm:
                upward.append(f"{mod} (layer {lm}, {km}) imports {d} (layer {ld}, {kd})")
    assert upward == []


def test_the_layer_check_sees_an_upward_import():
    assert layer_of("pedphone_lib.hands.stage") == (4, "hands.stage")
    assert layer_of("pedphone_lib.hands.esvm.mining") == (2, "hands")
    assert layer_of("pedphone_lib.classify.diagnosis")[0] > layer_of("pedphone_lib.hands.window")[0]


def test_the_stage_artefacts_table_names_the_stages_folders_and_notebooks(tmp_path, monkeypatch):
    import pytest

    from pedphone_lib import paths
    from pedphone_lib.hands import stage as hands_stage
    from pedphone_lib.pose import stage as pose_stage
    from pedphone_lib.tracking import stage as tracking_stage

    monkeypatch.setenv("PEDPHONE_DATA", str(tmp_path))
    folders = {stage for stage, _ in paths.ARTEFACTS.values()}
    assert {pose_stage.STAGE, hands_stage.STAGE, tracking_stage.STAGE} <= folders
    assert paths.artefact("smoke", 3, "esvm_ensemble") == tmp_path / "work" / "smoke-s3" / "03_esvm" / "ensemble.npz"
    with pytest.raises(paths.MissingStageOutput, match="run notebooks/03_exemplar_svms.ipynb first"):
        paths.require_artefact("smoke", 3, "esvm_ensemble", "the ensemble")
    with pytest.raises(KeyError, match="unknown stage artefact"):
        paths.artefact("smoke", 0, "nothing")


def function_level_imports_without_reason(root: Path = ROOT) -> list[str]:
    """Imports inside functions with no comment saying why: on the line itself, or on a line
    just above the group of imports it belongs to ("file:line: statement")."""
    found = []
    for path in sorted(root.rglob("*.py")):
        lines = path.read_text(encoding="utf-8").splitlines()
        for node in ast.walk(ast.parse("\n".join(lines))):
            if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            for sub in ast.walk(node):
                if not isinstance(sub, (ast.Import, ast.ImportFrom)):
                    continue
                if "#" in lines[sub.lineno - 1]:
                    continue
                k = sub.lineno - 2                  # walk up over the imports of the same group
                while k >= 0 and lines[k].strip().startswith(("import ", "from ")) and "#" not in lines[k]:
                    k -= 1
                if k >= 0 and ("#" in lines[k] and lines[k].strip().startswith(("#", "import ", "from ", "try:"))):
                    continue
                found.append(f"{path.relative_to(root.parent)}:{sub.lineno}: {lines[sub.lineno - 1].strip()}")
    return found


def test_imports_sit_at_the_top_unless_a_comment_says_why():
    assert function_level_imports_without_reason() == []


def test_the_import_check_sees_an_unexplained_import(tmp_path):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "a.py").write_text("def f():\n    import json\n    return json\n\n\n"
                              "def g():\n    # cv2 is slow to import and only drawing needs it\n    import cv2\n"
                              "    import re\n    return cv2, re\n\n\ndef h():\n    import os  # the reason\n",
                              encoding="utf-8")
    assert function_level_imports_without_reason(pkg) == ["pkg/a.py:2: import json"]
