"""``quadtrack build``: every FMU the project makes, and whether they are current.

The block FMUs (FMI 2.0 and 3.0, and the clocked FMI 3.0 controllers made from them where a
C compiler builds their front) are built in a subprocess (fmus/build.py says why), the native
C twins, their assembled FMU and the master's stepping kernel (cosim/kernel.c) where gcc is
found, then the assembled Python FMUs ``QuadrotorTracking.fmu`` (FMI 2.0) and
``QuadrotorTracking3.fmu`` (FMI 3.0). :func:`ensure_fmus` rebuilds when an FMU or the kernel is
missing or older than the code it is made from.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

from quadtrack import process
from quadtrack.contract.errors import RunError, UsageError
from quadtrack.fmus.blocks import entries
from quadtrack.fmus.build import (
    FMI_VERSIONS,
    c_compiler,
    clocked_current,
    clocked_entries,
    clocked_filename,
    fmu_filename,
)
from quadtrack.paths import BUILD_DIR, ROOT

from ..catalog import system_file, system_path
from ..cosim import System, folder_problem, kernel
from .container import NAME as CONTAINER
from .container import NAME3 as CONTAINER3
from .container import build_container
from .native import NAME as NATIVE_CONTAINER
from .native import build_native_container


class BuildError(RunError):
    """An FMU could not be built (the compiler or the FMU build failed)."""


def expected_fmus() -> list[str]:
    """The names (without ``.fmu``) of every FMU :func:`build` makes on this machine."""
    # the block FMUs of every FMI version (<Block>.fmu, <Block>3.fmu)
    names = [fmu_filename(f.name, v).removesuffix(".fmu") for f in entries() for v in FMI_VERSIONS]
    if c_compiler():  # the clocked FMI 3.0 controllers need the front (<Block>3Clocked.fmu)
        names += [clocked_filename(e.name).removesuffix(".fmu") for e in clocked_entries()]
    if shutil.which("gcc"):  # the native twins (fmus/native/) and their assembled FMU
        from quadtrack.fmus.native.build import TWINS, TWINS3, TWINS3_CLOCKED

        names += [t.model_identifier for t in (*TWINS, *TWINS3, *TWINS3_CLOCKED)]
        names.append(NATIVE_CONTAINER)
    return names + [CONTAINER, CONTAINER3]


def _assembled_current(fmu: Path, members: list[Path], code: Path) -> bool:
    """An assembled FMU is current when it is newer than every FMU it packs and its build's
    code (``code``): it is made from nothing else."""
    if not fmu.is_file() or not all(m.is_file() for m in members):
        return False
    return fmu.stat().st_mtime >= max(p.stat().st_mtime for p in [*members, code])


def stale_fmus(dest: Path = BUILD_DIR) -> list[str]:
    """The FMUs (names without ``.fmu``) that a build of ``dest`` would make: missing, or
    built from inputs that have changed since (the content fingerprint stored beside each,
    quadtrack.fmus.fingerprint); an assembled FMU, missing or older than what it packs."""
    from quadtrack.fmus.build import current

    dest = Path(dest)
    cc = c_compiler()
    stale = [fmu_filename(e.name, v).removesuffix(".fmu") for e in entries()
             for v in FMI_VERSIONS if not current(e, dest, v, cc)]
    stale += [clocked_filename(e.name).removesuffix(".fmu") for e in clocked_entries()
              if not clocked_current(e, dest, cc)]
    blocks2 = [dest / fmu_filename(e.name, 2) for e in entries()]
    blocks3 = [dest / fmu_filename(e.name, 3) for e in entries()]
    if shutil.which("gcc"):
        from quadtrack.fmus.native import build as native

        twins = [*native.TWINS, *native.TWINS3, *native.TWINS3_CLOCKED]
        stale += [t.model_identifier for t in twins if not native.current(t, dest)]
        members = [dest / f"{t.model_identifier}.fmu" for t in native.TWINS]
        if not _assembled_current(dest / f"{NATIVE_CONTAINER}.fmu", members,
                                  Path(build_native_container.__code__.co_filename)):
            stale.append(NATIVE_CONTAINER)
    code = Path(build_container.__code__.co_filename)
    for name, members in ((CONTAINER, blocks2), (CONTAINER3, blocks3)):
        if not _assembled_current(dest / f"{name}.fmu", members, code):
            stale.append(name)
    return stale


def fmus_stale(dest: Path = BUILD_DIR) -> bool:
    """True if a build of ``dest`` would make an FMU (:func:`stale_fmus`)."""
    return bool(stale_fmus(dest))


def kernel_stale(dest: Path = BUILD_DIR) -> bool:
    """True where gcc is found and the master would load the stepping kernel from ``dest``
    (QUADTRACK_KERNEL neither 0 nor another path) but it is missing, older than kernel.c, or
    not the library its build recorded (its size and checksum: ``kernel.integrity_problem``)."""
    lib = Path(dest) / kernel.LIBRARY_NAME
    if not shutil.which("gcc") or kernel.requested() != str(lib):
        return False
    return _kernel_outdated(lib)


def _kernel_outdated(lib: Path) -> bool:
    """The kernel library ``lib`` is missing, older than kernel.c, or not the library its
    build recorded."""
    return (not lib.exists() or lib.stat().st_mtime < kernel.SOURCE.stat().st_mtime
            or kernel.integrity_problem(lib) is not None)  # cut short or changed: rebuilt


def build(dest: Path = BUILD_DIR, quiet: bool = False, progress=None,
          force: bool = False) -> list[Path]:
    """Build into ``dest`` every FMU whose inputs changed since it was built (all of them
    with ``force``): the block FMUs, the native C twins, their assembled FMU and the stepping
    kernel (where gcc is found), then the assembled FMUs. Returns the paths of the assembled
    FMUs and the kernel built; BuildError with the build's output if a step fails,
    UsageError (before anything is built) if ``dest`` cannot take files. ``progress(text)``
    is called as each step begins and, with ``quiet``, with each block FMU the build
    finishes (the first use's build says what it is doing)."""
    dest = Path(dest)
    step = progress or (lambda text: None)
    problem = folder_problem(dest, "the FMU folder")
    if problem:
        raise UsageError(f"{problem}; QUADTRACK_HOME chooses another")
    built = []
    stale = set(stale_fmus(dest)) if not force else None
    again = ["--force"] if force else []
    blocks = [fmu_filename(e.name, v).removesuffix(".fmu") for e in entries()
              for v in FMI_VERSIONS]
    if c_compiler():  # the clocked variants come with the block FMUs (fmus/build.py)
        blocks += [clocked_filename(e.name).removesuffix(".fmu") for e in clocked_entries()]
    todo = len(blocks) if force else len(stale & set(blocks))
    if todo:
        step(f"the block FMUs ({todo} of {len(blocks)}: {len(entries())} blocks, FMI 2.0 and "
             "3.0; the longest step)")
        proc = _run_build([sys.executable, "-m", "quadtrack.fmus.build", "-d", str(dest),
                           *again], quiet, progress)
        if proc.returncode != 0:
            raise BuildError(f"the block FMU build failed (exit {proc.returncode})"
                             + (f":\n{proc.stdout or ''}{proc.stderr}" if quiet else ""))
    lib = dest / kernel.LIBRARY_NAME  # built into any dest, loaded from the default one
    native_stale = force or stale - set(blocks) - {CONTAINER, CONTAINER3} or _kernel_outdated(lib)
    if shutil.which("gcc") and native_stale:
        step("the native C twins, their assembled FMU and the stepping kernel (gcc)")
        native = process.run_child([sys.executable, "-m", "quadtrack.fmus.native.build", "-d",
                                    str(dest), *again], cwd=ROOT, capture_output=True,
                                   text=True)
        if native.returncode != 0:
            raise BuildError(f"the native twins' build failed (exit {native.returncode}):\n"
                             f"{native.stdout}{native.stderr}")
        if not quiet and native.stdout.strip():
            print(native.stdout.strip())
        if force or NATIVE_CONTAINER in stale or _newer_members(dest, NATIVE_CONTAINER):
            built.append(build_native_container(dest))
        if force or _kernel_outdated(lib):
            try:
                built.append(kernel.build(lib))
            except kernel.KernelError as exc:
                raise BuildError(str(exc)) from exc
    elif not quiet and not shutil.which("gcc"):
        print("no gcc: skipped the native twins (<Block>C.fmu, <Block>C3.fmu) and "
              f"{NATIVE_CONTAINER}.fmu; the master's stepping kernel is not built either (it "
              "runs its Python loop)")
    stale = set(stale_fmus(dest)) if not force else None  # after the blocks were built
    if force or {CONTAINER, CONTAINER3} & stale:
        step("the assembled FMUs (QuadrotorTracking, QuadrotorTracking3)")
    if force or CONTAINER in stale:
        system = System.load(system_file("pcstsm", "ground"), fmu_dir=dest)
        built.append(build_container(system, dest / f"{CONTAINER}.fmu"))
    if force or CONTAINER3 in stale:
        system3 = System.load(system_path("pcstsm-fmi3"), fmu_dir=dest)
        built.append(build_container(system3, dest / f"{CONTAINER3}.fmu", name=CONTAINER3))
    if not quiet:
        for path in built:
            print(f"built {path}")
    return built


def _newer_members(dest: Path, name: str) -> bool:
    """True if the native container ``name`` is missing or older than a twin it packs (a twin
    just rebuilt)."""
    from quadtrack.fmus.native.build import TWINS

    members = [dest / f"{t.model_identifier}.fmu" for t in TWINS]
    return not _assembled_current(dest / f"{name}.fmu", members,
                                  Path(build_native_container.__code__.co_filename))


def _run_build(cmd: list[str], quiet: bool, progress):
    """Run the block build ``cmd``; with ``quiet`` and ``progress``, each FMU it reports
    built goes to ``progress`` as it comes (its output is kept for an error)."""
    if not (quiet and progress):
        return process.run_child(cmd, cwd=ROOT, capture_output=quiet, text=True)
    import subprocess

    lines = []
    with subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                          text=True) as child:
        try:
            for line in child.stdout:
                lines.append(line)
                if line.startswith(("built ", "warning")) or "current" in line:
                    progress("  " + line.strip())
        except BaseException:
            with process.hold():  # stopped: the child ends its own build and cleans up
                child.terminate()
                child.wait()
            raise
    return subprocess.CompletedProcess(cmd, child.returncode, "".join(lines), "")


def ensure_fmus(dest: Path = BUILD_DIR) -> None:
    """Build the FMUs into ``dest`` if one is missing or stale, else the stepping kernel alone
    if it is (a line on stdout says so)."""
    stale = stale_fmus(dest)
    if stale:
        every = len(stale) == len(expected_fmus())
        print(f"building {'the' if every else len(stale)} FMUs into {dest}"
              + (", once (about half a minute" if every else " (their sources changed")
              + "; `quadtrack build` does it ahead):", flush=True)
        build(dest, quiet=True, progress=lambda text: print(f"  {text}" + (
            "" if text.startswith("  ") else " ..."), flush=True))
    elif kernel_stale(dest):
        print(f"building the stepping kernel ({dest}) ...", flush=True)
        try:
            kernel.build(dest / kernel.LIBRARY_NAME)
        except kernel.KernelError as exc:
            raise BuildError(str(exc)) from exc
