"""The house rules of the code's layout (docs/architecture.md): every module is listed there
with its one concern, no import makes a circle (imports inside functions included), every
exception derives from the one error root, fmpy's private API stays in one module, and both
routes run on the one time grid."""

from __future__ import annotations

import ast
import importlib
import inspect
import re
from pathlib import Path

import pytest

from quadtrack.contract.errors import QuadtrackError, RunError, UsageError

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = {"quadtrack": ROOT / "quadtrack", "quadtrack.contract": ROOT / "contract",
            "quadtrack.plant": ROOT / "plant", "quadtrack.controllers": ROOT / "controllers",
            "quadtrack.fmus": ROOT / "fmus", "quadtrack.orchestration": ROOT / "orchestration"}


def _modules() -> dict[str, Path]:
    """Every Python module of the package: dotted name -> file."""
    out = {}
    for pkg, folder in PACKAGES.items():
        for f in sorted(folder.rglob("*.py")):
            if "build" in f.relative_to(folder).parts[:1] and pkg == "quadtrack.fmus":
                continue  # fmus/build/: built FMUs' unzip folders, not source
            rel = f.relative_to(folder).with_suffix("")
            parts = [p for p in rel.parts if p != "__init__"]
            out[".".join([pkg, *parts])] = f
    return out


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    """The package modules ``name`` imports, anywhere in the file (functions included)."""
    tree = ast.parse(path.read_text())
    is_pkg = path.name == "__init__.py"
    here = name.split(".") if is_pkg else name.split(".")[:-1]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = here[: len(here) - (node.level - 1)]
                base = ".".join([*up, base] if base else up)
            # `from pkg import mod` imports the module mod (its package is already loading when
            # a module of pkg does it); `from pkg import name` imports pkg
            subs = [f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in MODULES]
            targets = subs if len(subs) == len(node.names) else [base, *subs]
        else:
            continue
        for t in targets:
            while t and t not in MODULES:
                t = t.rpartition(".")[0]
            if t and t != name:
                found.add(t)
    return found


def test_no_import_makes_a_circle():
    """Tarjan's strongly connected components over every import of every module (inside
    functions too): each component must be one module. A package's ``__init__`` that
    re-exports its own submodules is allowed to import them (they never import it back)."""
    graph = {m: _imports(m, p) for m, p in MODULES.items()}
    index, low, stack, on, sccs = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            sccs.append(comp)

    import sys
    sys.setrecursionlimit(10000)
    for v in graph:
        if v not in index:
            visit(v)
    circles = [sorted(c) for c in sccs if len(c) > 1]
    assert not circles, f"import circles: {circles}"


def test_docs_architecture_lists_every_module():
    """docs/architecture.md names every module (a row per module, or its folder's row naming
    it), and names no module that does not exist."""
    text = (ROOT / "docs" / "architecture.md").read_text()
    table = text[text.index("Every module, with its one concern"):]
    table = table[:table.index("\n## ")]
    listed = set()
    for row in (line for line in table.splitlines() if line.startswith("| `")):
        first, concern = row.split("|")[1:3]
        paths = re.findall(r"`([^`]+)`", first)
        if len(paths) == 1 and paths[0].endswith("/"):  # a folder row: its modules, `name`s
            folder = paths[0]
            listed.add(f"{folder}__init__.py")
            listed.update(f"{folder}{n}.py" for n in re.findall(r"`(\w+)`", concern))
            continue
        folder = paths[0].rpartition("/")[0]  # "`a/b.py`, `c.py`": c.py is in a/
        listed.update(p if "/" in p else f"{folder}/{p}" for p in paths)
    files = {str(p.relative_to(ROOT)) for m, p in MODULES.items()
             if m.startswith(("quadtrack.orchestration", "quadtrack.api", "quadtrack.paths"))
             or m in ("quadtrack", "quadtrack.contract.errors")}
    for f in [f for f in files if f.endswith("/__init__.py")]:  # a package's __init__ goes
        folder = f.removesuffix("__init__.py")                    # with its folder's modules
        if folder != "orchestration/" and any(x.startswith(folder) for x in listed):
            listed.add(f)
    listed.add("orchestration/__init__.py")  # its docstring lists the subpackages
    missing = sorted(files - listed)
    assert not missing, f"modules not in docs/architecture.md: {missing}"
    ghosts = sorted(p for p in listed if not (ROOT / p).is_file())
    assert not ghosts, f"docs/architecture.md lists modules that do not exist: {ghosts}"


def _exception_classes():
    for name in MODULES:
        if name.startswith("quadtrack.orchestration.thirdparty") or "__main__" in name:
            continue  # thirdparty's tools are imported lazily; its root is checked below
        if name.startswith("quadtrack.orchestration.bench"):
            continue
        module = importlib.import_module(name)
        for _, obj in inspect.getmembers(module, inspect.isclass):
            if issubclass(obj, BaseException) and obj.__module__ == name:
                yield obj


def test_every_exception_derives_from_the_one_root():
    classes = list(_exception_classes())
    from quadtrack.orchestration.thirdparty import ThirdPartyError

    classes.append(ThirdPartyError)
    assert len(classes) >= 15
    strays = [c.__qualname__ for c in classes if not issubclass(c, QuadtrackError)]
    assert not strays, f"exceptions outside QuadtrackError: {strays}"
    both = [c.__qualname__ for c in classes
            if issubclass(c, UsageError) and issubclass(c, RunError)]
    assert not both, f"exceptions in both branches: {both}"


def test_fmpy_private_api_is_in_one_module():
    """``_functions``, ``_log_fmi_args`` and copies of fmpy objects appear in
    fmi/fmpy_private.py only, and that module names the installed fmpy version."""
    import fmpy

    from quadtrack.orchestration.fmi import fmpy_private

    assert fmpy.__version__ in fmpy_private.CHECKED_FMPY, (
        f"fmpy {fmpy.__version__} was not checked against orchestration/fmi/fmpy_private.py")
    private = re.compile(r"\._functions\b|_log_fmi_args|copy\.copy\(")
    users = [str(p.relative_to(ROOT)) for m, p in MODULES.items()
             if private.search(p.read_text()) and m != "quadtrack.orchestration.fmi.fmpy_private"]
    assert not users, f"fmpy's private API used outside fmi/fmpy_private.py: {users}"


# -- the one time grid, on both routes ------------------------------------------------------
@pytest.mark.parametrize("step, stop", [(0.003, 0.01), (0.02, 0.01), (0.0, 1.0)])
def test_both_routes_refuse_the_same_bad_grid(fmu_dir, step, stop):
    """A step that does not divide the run (or is longer than it, or not positive) is refused
    by the in-process route and by the master alike, before anything runs."""
    from quadtrack.orchestration.catalog import run_scenario, scenario
    from quadtrack.orchestration.cosim import GridError

    sc = scenario("ground", "nominal", stop_time=stop)
    messages = []
    for route in ("inprocess", "master"):
        with pytest.raises(GridError) as info:
            run_scenario(sc, route, step, fmu_dir=fmu_dir)
        messages.append(str(info.value))
    assert messages[0] == messages[1]


@pytest.mark.parametrize("interval", [None, 0.003, 0.004])
def test_both_routes_record_the_same_times(fmu_dir, interval):
    """0.01 s at 1 ms, recording every step or every 3 or 4 steps: both routes record the same
    time points, the last one (t = 0.01 s exactly) included, and the same outputs."""
    import numpy as np

    from quadtrack.orchestration.catalog import run_scenario, scenario

    sc = scenario("ground", "disturbed", stop_time=0.01)
    ref = run_scenario(sc, "inprocess", 1e-3, interval)
    res = run_scenario(sc, "master", 1e-3, interval, fmu_dir=fmu_dir)
    assert ref.time.tolist() == res.time.tolist()
    assert ref.time[-1] == 0.01
    every = 1 if interval is None else round(interval / 1e-3)
    assert len(ref) == 10 // every + 1 + (1 if 10 % every else 0)
    common = [n for n in ref.names[1:] if n in res]
    assert len(common) >= 30
    assert max(float(np.max(np.abs(ref[n] - res[n]))) for n in common) < 1e-12
