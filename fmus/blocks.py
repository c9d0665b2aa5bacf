"""The block registry: the one list of blocks the build, the reference results, the
in-process runner, the system generator and the docs read.

Adding a block means writing its model file (a :class:`quadtrack.contract.protocol.Model` class
whose ``block`` is its :class:`~quadtrack.contract.variables.Block`) and one :class:`Entry` here,
or, for a plug-in or a test, one :func:`register` call from its own module. Entries name their model
by module path; registering imports it (the name comes from its Block). It lives in fmus/, the
first layer above the models, because it imports them (contract/ sits below them).

Systems are named lists of registered blocks (``pcstsm``, ``smc2``, ``pcstsm-sensed``,
``smc2-sensed``); their wiring follows from the signal names (:func:`connections`). Where two
blocks of a system output the same name (a sensed system's true target and its estimate), the
system says which one each reader takes (its ``links``).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field

#: the one top-level package of the project; built-in blocks live in its subpackages
TOP = "quadtrack"
#: the subpackages of quadtrack every FMU carries (the vocabulary and the built-in models)
CORE_PACKAGES = ("contract", "plant", "controllers")


@dataclass(frozen=True)
class Entry:
    """One registered block: the model class ``model`` of module ``module``.

    ``name``, the :class:`Block` and the kind all follow from ``model_class.block``.
    """

    module: str
    model: str
    _cls: list = field(default_factory=list, repr=False, compare=False)

    @property
    def model_class(self):
        """The model class (imports the module on first use)."""
        if not self._cls:
            cls = getattr(importlib.import_module(self.module), self.model)
            for attr in ("block", "outputs", "advance", "get_state", "set_state"):
                if not hasattr(cls, attr):
                    raise TypeError(f"{self.module}.{self.model} has no {attr!r}: not a block "
                                    "model (contract/protocol.py)")
            self._cls.append(cls)
        return self._cls[0]

    @property
    def block(self):
        """The block's contract, :class:`quadtrack.contract.variables.Block`."""
        return self.model_class.block

    @property
    def name(self) -> str:
        return self.block.name

    @property
    def package(self) -> str:
        """The package the model code lives in, as its FMU carries it: the quadtrack subpackage
        of a built-in block (``plant``), the top-level package of a plug-in (``qtlowpass``)."""
        parts = self.module.split(".")
        return parts[1] if parts[0] == TOP and len(parts) > 2 else parts[0]


_BLOCKS: dict[str, Entry] = {}
_SYSTEMS: dict[str, tuple[str, ...]] = {}
_LINKS: dict[str, tuple[tuple[str, str], ...]] = {}


def register(entry: Entry) -> Entry:
    """Add ``entry``; ValueError if a block of that name is registered already."""
    top = entry.module.split(".")[0]
    if top != TOP and top in CORE_PACKAGES:  # its FMU would carry quadtrack's package instead
        raise ValueError(f"{entry.module}: a plug-in's package may not be named {top}, like "
                         f"{TOP}.{top}")
    name = entry.name
    if name in _BLOCKS:
        raise ValueError(f"a block named {name} is registered already "
                         f"({_BLOCKS[name].module}.{_BLOCKS[name].model})")
    _BLOCKS[name] = entry
    return entry


def unregister(name: str) -> None:
    """Remove the block ``name`` (and nothing else): for tests and plug-ins that clean up."""
    if any(name in blocks for blocks in _SYSTEMS.values()):
        raise ValueError(f"block {name} is part of a registered system")
    del _BLOCKS[name]


def register_system(name: str, blocks: tuple[str, ...],
                    links: tuple[tuple[str, str], ...] = ()) -> None:
    """Add the system ``name``: registered blocks, wired by signal name. ``links``: (producer,
    reader) pairs saying which producer a reader takes a signal from when several blocks of the
    system output it; ValueError if a reader is left with such a choice."""
    unknown = [b for b in blocks if b not in _BLOCKS]
    unknown += [b for pair in links for b in pair if b not in blocks and b not in unknown]
    if unknown:
        raise ValueError(f"system {name}: no registered block {', '.join(unknown)}")
    if name in _SYSTEMS:
        raise ValueError(f"a system named {name} is registered already")
    connections([_BLOCKS[b].block for b in blocks], links, system=name)  # ambiguity: refused
    _SYSTEMS[name] = tuple(blocks)
    _LINKS[name] = tuple(links)


def connections(blocks, links=(), system: str = "the system") -> list[tuple[str, str, str, str]]:
    """(producer, signal, reader, signal) of every input of ``blocks`` (``Block``s) that some
    block outputs: the one block with an output of that name, or, where several have one, the
    producer ``links`` pairs with the reader. In block order, then input order."""
    producers: dict[str, list[str]] = {}
    for b in blocks:
        for n in b.output_names:
            producers.setdefault(n, []).append(b.name)
    chosen = {reader: producer for producer, reader in links}
    out = []
    for b in blocks:
        for n in b.input_names:
            candidates = producers.get(n, [])
            if len(candidates) > 1:
                src = chosen.get(b.name)
                if src not in candidates:
                    raise ValueError(f"{system}: input {b.name}.{n} is an output of "
                                     f"{' and '.join(candidates)}; link one of them to "
                                     f"{b.name}")
            elif candidates:
                src = candidates[0]
            else:
                continue
            out.append((src, n, b.name, n))
    return out


def links(name: str) -> tuple[tuple[str, str], ...]:
    """The (producer, reader) links of the registered system ``name`` (none if unknown)."""
    return _LINKS.get(name, ())


def wiring(name: str) -> list[tuple[str, str, str, str]]:
    """The connections of the registered system ``name``, see :func:`connections`."""
    return connections([e.block for e in system(name)], links(name), system=name)


def entries() -> tuple[Entry, ...]:
    """Every registered block, in registration order."""
    return tuple(_BLOCKS.values())


def registered() -> tuple[str, ...]:
    """The names of the registered blocks."""
    return tuple(_BLOCKS)


def entry(name: str) -> Entry:
    """The registered block ``name``; KeyError listing the known ones otherwise."""
    try:
        return _BLOCKS[name]
    except KeyError:
        raise KeyError(f"no registered block {name!r}; known: {', '.join(_BLOCKS)}") from None


def systems() -> dict[str, tuple[Entry, ...]]:
    """System name -> its blocks."""
    return {s: tuple(_BLOCKS[b] for b in blocks) for s, blocks in _SYSTEMS.items()}


def system(name: str) -> tuple[Entry, ...]:
    """The blocks of system ``name``; KeyError listing the known ones otherwise."""
    if name not in _SYSTEMS:
        raise KeyError(f"no registered system {name!r}; known: {', '.join(_SYSTEMS)}")
    return tuple(_BLOCKS[b] for b in _SYSTEMS[name])


def packages(e: Entry) -> tuple[str, ...]:
    """The packages an FMU of ``e`` carries: the core ones and the block's own."""
    return CORE_PACKAGES if e.package in CORE_PACKAGES else (*CORE_PACKAGES, e.package)


def source_package(package: str) -> str:
    """The importable name in the host of a package :func:`packages` lists."""
    return f"{TOP}.{package}" if package in CORE_PACKAGES else package


# -- the built-in blocks and systems ----------------------------------------------------------
for _module, _model in (("plant.quadrotor", "Quadrotor"), ("plant.target", "Target"),
                        ("plant.disturbance", "Disturbance"), ("controllers.apfpc", "APFPC"),
                        ("controllers.stsm", "STSM"), ("controllers.smc2", "SMC2"),
                        ("plant.sensor", "TargetSensor"),
                        ("controllers.estimator", "TargetEstimator")):
    register(Entry(f"{TOP}.{_module}", _model))
register_system("pcstsm", ("TargetTrajectory", "PaperDisturbance", "QuadrotorPlant",
                           "APFPCPositionController", "STSMAttitudeController"))
register_system("smc2", ("TargetTrajectory", "PaperDisturbance", "QuadrotorPlant",
                         "SMC2Controller"))
# the sensed systems (issue 12): the sensor reads the true target, the controller the estimate
register_system("pcstsm-sensed",
                ("TargetTrajectory", "TargetSensor", "TargetEstimator", "PaperDisturbance",
                 "QuadrotorPlant", "APFPCPositionController", "STSMAttitudeController"),
                links=(("TargetTrajectory", "TargetSensor"),
                       ("TargetEstimator", "APFPCPositionController")))
register_system("smc2-sensed",
                ("TargetTrajectory", "TargetSensor", "TargetEstimator", "PaperDisturbance",
                 "QuadrotorPlant", "SMC2Controller"),
                links=(("TargetTrajectory", "TargetSensor"), ("TargetEstimator", "SMC2Controller")))
