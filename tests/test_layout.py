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
from tree import ROOT

from quadtrack.contract.errors import QuadtrackError, RunError, UsageError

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


# -- the test house ------------------------------------------------------------------------------
TESTS = ROOT / "tests"
#: the folders where a source folder's tests live: its own room under tests/unit/, and the tier
#: of what it needs (built FMUs, subprocesses)
ROOM_TESTS = {"quadtrack.contract": ("unit/contract",), "quadtrack.plant": ("unit/plant",),
              "quadtrack.controllers": ("unit/controllers",),
              "quadtrack.fmus": ("unit/fmus", "fmus"),
              "quadtrack.orchestration": ("unit/orchestration", "fmus", "cli", "e2e"),
              "quadtrack": ("unit/quadtrack", "fmus", "cli", "e2e")}
#: modules no test imports by name, and the test that runs them: (its file, the words in it
#: that run the module: a subcommand, a console script, a -m entry point, a block's FMU)
THROUGH = {
    "quadtrack.api": ("fmus/test_api.py", "quadtrack.simulate("),
    "quadtrack.lazy": ("fmus/test_api.py", "quadtrack.simulate("),
    "quadtrack.fmus.fmi2": ("fmus/test_call_sequence.py", "FMU2Slave"),
    "quadtrack.fmus.fmi3": ("fmus/test_call_sequence.py", "FMU3Slave"),
    "quadtrack.fmus.runtime": ("fmus/test_call_sequence.py", "test_call_in_state"),
    "quadtrack.fmus.model_description": ("fmus/test_fmus.py",
                                         "test_model_description_is_the_block_contract"),
    "quadtrack.orchestration.commands.campaign": ("e2e/test_campaign.py", '"campaign"'),
    "quadtrack.orchestration.campaigns.falsify_report": ("e2e/test_stl_campaigns.py",
                                                         '"falsify"'),
    "quadtrack.orchestration.commands.export": ("e2e/test_ssp_package.py", '"export-ssp"'),
    "quadtrack.orchestration.commands.reproduce": ("cli/test_bad_input.py", '"reproduce"'),
    "quadtrack.orchestration.commands.tools": ("cli/test_edges.py", '("systems", "variables")'),
    # every FmuInstance's fmpy slave is made and logged by it
    "quadtrack.orchestration.fmi.fmpy_private": ("fmus/test_fmu_driver.py", "FmuInstance("),
    "quadtrack.orchestration.cosim.inprocess": ("fmus/test_master.py", "inprocess"),
    "quadtrack.orchestration.cosim.routes": ("fmus/test_master.py", "across routes"),
    "quadtrack.orchestration.cosim.schedule": ("fmus/test_master.py", "jacobi"),
    **{f"quadtrack.orchestration.linearize.{m}": ("fmus/test_linearize.py", "linearize")
       for m in ("attitude", "jacobian", "paths", "position", "systems")},
    **{f"quadtrack.orchestration.thirdparty.{m}": ("e2e/test_thirdparty.py", "thirdparty")
       for m in ("cli", "env", "isolate", "libcosim", "modelica", "pid", "systemfiles",
                 "toolbox")},
}
#: the folders whose modules are no product code to test: the benchmarks print figures
#: (``make bench``); nothing in them is asserted
NOT_TESTED = ("quadtrack.orchestration.bench.",)


def _tested_modules(test: Path) -> set[str]:
    """The package modules a test file imports by name (a name a package re-exports counts
    for the module that defines it)."""
    found = set()
    for node in ast.walk(ast.parse(test.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("quadtrack"):
            found.add(node.module)
            for a in node.names:
                found.add(f"{node.module}.{a.name}")
                obj = getattr(importlib.import_module(node.module), a.name, None)
                found.add(obj.__name__ if inspect.ismodule(obj) else
                          getattr(obj, "__module__", None))
    return found & set(MODULES)


def _room(module: str) -> tuple[str, ...]:
    pkg = max((p for p in ROOM_TESTS if module.startswith(p + ".")), key=len)
    return ROOM_TESTS[pkg]


def test_every_source_module_has_tests_in_its_room():
    """A module's tests are in its room's folder (tests/unit/<room>/ or the tier of what it
    needs): a test there imports it, or THROUGH names the test that runs it."""
    by_folder: dict[str, set[str]] = {}
    for test in TESTS.rglob("test_*.py"):
        rel = str(test.parent.relative_to(TESTS))
        by_folder.setdefault(rel, set()).update(_tested_modules(test))
    missing = []
    for module, path in MODULES.items():
        if path.name in ("__init__.py", "__main__.py") or module.startswith(NOT_TESTED):
            continue
        if module in THROUGH:
            test, words = THROUGH[module]
            assert words in (TESTS / test).read_text(), (module, test, words)
            assert test.startswith(_room(module)), (module, test)
            continue
        rooms = _room(module)
        if not any(m == module for folder, mods in by_folder.items()
                   if folder.startswith(rooms) for m in mods):
            missing.append(f"{module} (tests/{'/, tests/'.join(rooms)}/)")
    assert not missing, "modules without tests in their room:\n  " + "\n  ".join(missing)


def test_test_files_have_unique_names_and_sit_in_a_tier():
    """One name per test file (a newcomer greps for it), and every test file in a tier folder
    but this one."""
    names = [t.name for t in TESTS.rglob("test_*.py")]
    assert len(names) == len(set(names)), sorted(n for n in names if names.count(n) > 1)
    loose = [t.name for t in TESTS.glob("test_*.py") if t.name != "test_layout.py"]
    assert not loose, loose


# -- the FMI state table -------------------------------------------------------------------------
#: a state's name as a string, a C mask built from state names, a Python set of states: what
#: only fmus/states.py may write
STATE_COPY = re.compile(
    r'"(Instantiated|InitializationMode|StepComplete|StepMode|Terminated|EventMode|'
    r'ContinuousTimeMode)"'
    r"|IN\((INSTANTIATED|INIT|STEP|TERMINATED|ERROR|EVENT|CONT)\)"
    r"|[({]\s*(INSTANTIATED|INITIALIZATION|STEP_COMPLETE|TERMINATED|ERROR|EVENT|CONTINUOUS)"
    r"\s*[,)}]")


def test_the_fmi_state_table_is_written_once():
    """The states, the calls allowed in each and the words of a refusal live in fmus/states.py
    alone: no other C or Python source spells a state's name or a set of states."""
    table = ROOT / "fmus" / "states.py"
    sources = [p for p in MODULES.values() if p != table]
    sources += [p for d in ("fmus/native", "fmus/shim") for p in (ROOT / d).glob("*.[ch]")]
    copies = [f"{p.relative_to(ROOT)}:{n}: {line.strip()}" for p in sources
              for n, line in enumerate(p.read_text().splitlines(), 1)
              if STATE_COPY.search(line)]
    assert not copies, "a second copy of the FMI state table:\n  " + "\n  ".join(copies)
    assert STATE_COPY.search(table.read_text())  # the pattern finds the one copy
