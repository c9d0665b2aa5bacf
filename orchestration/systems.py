"""The system files the repository keeps (orchestration/systems/), generated from the block
contracts and the scenario table so that they cannot drift from them.

* ``pcstsm.ssd``, ``smc2.ssd``: the two systems of docs/interfaces.md, wired by name, with the
  ground case bound; ``pcstsm-aerial.ssd``, ``smc2-aerial.ssd``: the same with the aerial case.
* ``pcstsm-native.ssd``: ``pcstsm.ssd`` with the plant's source the native C FMU
  (fmus/native/), nothing else changed.
* ``ground.ssv``, ``aerial.ssv``: the case (initial state, target path).
* ``disturbed.ssv``, ``heavy.ssv``, ``light.ssv``: the variations, applied on top.
* ``pcstsm-sensed.ssd``, ``smc2-sensed.ssd`` (and ``-aerial``): the sensed systems of
  fmus/blocks.py; ``sensor-<grade>.ssv``: their sensor grades (orchestration/sensing.py).

Every system file of the repository is written by :func:`components` and
:func:`quadtrack.orchestration.ssp.ssd_text` (the third-party systems too:
orchestration/thirdparty/systemfiles.py). ``python -m quadtrack.orchestration.systems`` rewrites
them; tests/test_master.py checks they are current.
"""

from __future__ import annotations

import sys
from pathlib import Path

from quadtrack.fmus import blocks as registry

from .scenarios import VARIATIONS, scenario
from .ssp import ssd_text, ssv_text

SYSTEMS_DIR = Path(__file__).resolve().parent / "systems"
FMU_SOURCE = "../../fmus/build/{}.fmu"  # relative to SYSTEMS_DIR


def wiring(blocks) -> list[tuple[str, str, str, str]]:
    """Connections by name: each input from the one block that outputs the same name
    (:func:`fmus.blocks.connections` without links)."""
    return registry.connections(blocks)


def _connectors(block):
    c = {n: ("input", "Real") for n in block.input_names}
    c.update({n: ("output", "Real") for n in block.output_names})
    c.update({p.name: ("parameter", p.kind) for p in block.parameters})
    return c


def components(blocks, sources: dict[str, str] | None = None) -> list[tuple]:
    """The ``ssd_text`` component entries of ``blocks``: each named after its block, its FMU
    ``FMU_SOURCE`` of the block's name (or of ``sources[block name]``, another FMU with the
    same contract), its connectors from the block, no inline values."""
    sources = sources or {}
    return [(b.name, FMU_SOURCE.format(sources.get(b.name, b.name)), _connectors(b), {})
            for b in blocks]


def _flat(params: dict[str, dict[str, float]]) -> dict[str, float]:
    return {f"{comp}.{k}": v for comp, vals in params.items() for k, v in vals.items()}


def files() -> dict[str, str]:
    """File name -> text of every generated system file."""
    out = {}
    for case in ("ground", "aerial"):
        sc = scenario(case, "nominal")
        out[f"{case}.ssv"] = ssv_text(case, _flat(sc.params))
    base = scenario("ground", "nominal").params
    for var in VARIATIONS:
        if var == "nominal":
            continue
        sc = scenario("ground", var)
        changed = {comp: {k: v for k, v in vals.items() if base.get(comp, {}).get(k) != v}
                   for comp, vals in sc.params.items()}
        # mass/inertia scaling does not depend on the case; the target/initial state do
        changed.pop("TargetTrajectory", None)
        changed["QuadrotorPlant"] = {k: v for k, v in changed.get("QuadrotorPlant", {}).items()
                                     if k in ("m", "Ixx", "Iyy", "Izz")}
        out[f"{var}.ssv"] = ssv_text(var, _flat({k: v for k, v in changed.items() if v}))
    for system, entries in registry.systems().items():  # the block lists: fmus/blocks.py
        blocks = [e.block for e in entries]
        comps = components(blocks)
        for case, suffix in (("ground", ""), ("aerial", "-aerial")):
            out[f"{system}{suffix}.ssd"] = ssd_text(f"{system}{suffix}", comps,
                                                    registry.wiring(system),
                                                    bound_ssv=f"{case}.ssv")
    from quadtrack.fmus.native.build import MODEL_IDENTIFIER  # the native plant's FMU file name

    from .native import native_all_text  # every block native: only the sources differ
    from .sensing import grade_files  # the sensor grades of the sensed systems

    blocks = [e.block for e in registry.system("pcstsm")]
    out["pcstsm-native.ssd"] = ssd_text(
        "pcstsm", components(blocks, {"QuadrotorPlant": MODEL_IDENTIFIER}),
        registry.wiring("pcstsm"),
        bound_ssv="ground.ssv")
    for system in ("pcstsm", "smc2"):  # the paper's systems, every block native
        blocks = [e.block for e in registry.system(system)]
        out[f"{system}-native-all.ssd"] = native_all_text(out[f"{system}.ssd"], blocks)
    out.update(grade_files())
    return out


def write(directory: Path = SYSTEMS_DIR) -> list[Path]:
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, text in files().items():
        p = directory / name
        p.write_text(text)
        paths.append(p)
    return paths


def system_file(controller: str, case: str) -> Path:
    """The .ssd of ``controller`` (pcstsm | smc2) and ``case`` (ground | aerial)."""
    return SYSTEMS_DIR / f"{controller}{'' if case == 'ground' else '-aerial'}.ssd"


def variation_files(variation: str) -> list[Path]:
    """The .ssv files to apply for ``variation`` (none for nominal)."""
    return [] if variation == "nominal" else [SYSTEMS_DIR / f"{variation}.ssv"]


if __name__ == "__main__":
    for p in write():
        print(p)
    sys.exit(0)
