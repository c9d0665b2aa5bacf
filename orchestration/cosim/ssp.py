"""SSP 1.0 system structure files: read ``.ssd`` (components, connections, parameter bindings),
``.ssv`` (parameter sets) and ``.ssp`` packages (a zip of ``SystemStructure.ssd`` and its
resources, :mod:`.package` writes them), and write the ones the repository keeps.

A system file names each component's FMU (``source``, relative to the .ssd), its parameter
values (inline ``ssv:ParameterValues`` or a bound ``.ssv`` file) and its connections. The
systems the repository generates (orchestration/catalog/systems.py) connect by name: each input
to the output of the same contract name (contract/signals.py). The format itself, and so the
reader here, takes any connection from an output to an input of the same type; that is how a
third-party block with its own port names is wired in (``pcstsm-pid.ssd``). Swapping a block
whose ports follow the contract means editing its component's ``source`` only.

A component's own rate (a multi-rate system, orchestration/cosim/schedule.py) is an
annotation of the component, which importers that do not know it skip (SSP 1.0, 1.5)::

    <ssd:Annotations>
      <ssc:Annotation type="org.quadtrack.rate"><qt:Rate hz="100"/></ssc:Annotation>
    </ssd:Annotations>
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

from quadtrack.contract.errors import UsageError

from .validate import parse_integer, parse_number

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "qt": "https://quadtrack.org/ssp/rate",
}
for _p, _u in NS.items():
    ET.register_namespace(_p, _u)


class SystemFileError(UsageError):
    """A system or parameter file is malformed or refers to something that does not exist."""


#: the annotation type of a component's own rate (reverse domain notation, SSP 1.0 4.1.2)
RATE_ANNOTATION = "org.quadtrack.rate"


@dataclass
class ComponentDesc:
    """One component: its FMU (``source``), its values and, for each value, where it came
    from (``sources``: the .ssd, a .ssv file, ``--start-values`` ...; named in errors), and
    the connectors its ``.ssd`` declares (``{name: (kind, type)}``, checked against the FMU)."""

    name: str
    source: Path
    parameters: dict[str, float] = field(default_factory=dict)
    sources: dict[str, str] = field(default_factory=dict)
    connectors: dict[str, tuple[str, str]] = field(default_factory=dict)
    rate: float | None = None  #: its own rate (Hz) from its annotation; None: the base step

    def set(self, name: str, value, source: str) -> None:
        self.parameters[name] = value
        self.sources[name] = source


@dataclass
class SystemDesc:
    """A parsed system: components in file order, connections as
    ``(start_element, start_connector, end_element, end_connector)``."""

    name: str
    path: Path | None
    components: list[ComponentDesc]
    connections: list[tuple[str, str, str, str]]
    #: every file the description was read from, in reading order: the .ssd (an .ssp's
    #: extracted one), the .ssv files it binds, the parameter sets applied on top
    files: list[Path] = field(default_factory=list)

    def component(self, name: str) -> ComponentDesc:
        for c in self.components:
            if c.name == name:
                return c
        raise SystemFileError(f"system {self.name} has no component {name!r}")

    def apply(self, values: dict[str, float], source: str = "start values") -> None:
        """Apply ``{"Component.parameter": value}`` on top of the bound values; ``source``
        names where they came from (in the errors of the validation layer)."""
        for key, value in values.items():
            comp, sep, param = key.partition(".")
            if not sep or not param:
                raise SystemFileError(f"{source}: parameter {key!r}: expected "
                                      "'Component.parameter'")
            self.component(comp).set(param, value, source)


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


#: the system structure file of an SSP package, at the root of its zip
PACKAGE_SSD = "SystemStructure.ssd"


def package_ssd(path) -> Path:
    """The ``SystemStructure.ssd`` of the SSP package ``path`` (a ``.ssp`` zip), extracted
    once per process into a folder removed at exit; its ``source`` paths are relative to it.
    SystemFileError if ``path`` is not a zip or has no ``SystemStructure.ssd``."""
    from quadtrack.orchestration.fmi import FmuError, extracted  # FMI layer: packages only

    path = Path(path)
    if not path.is_file():
        raise SystemFileError(f"{path} does not exist")
    try:
        with zipfile.ZipFile(path) as z:
            if PACKAGE_SSD not in z.namelist():
                raise SystemFileError(f"{path}: an SSP package without {PACKAGE_SSD} at its "
                                      "root")
        return extracted(path, "quadtrack_ssp_") / PACKAGE_SSD
    except (zipfile.BadZipFile, OSError, FmuError) as exc:
        raise SystemFileError(f"{path}: not a readable SSP package ({exc})") from exc


def _parse(path: Path) -> ET.Element:
    if not path.is_file():
        raise SystemFileError(f"{path} does not exist")
    try:
        return ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise SystemFileError(f"{path} is not well-formed XML: {exc}") from exc


def _values(node: ET.Element, where: str) -> dict[str, float]:
    """Parameters of an ssv:ParameterSet element."""
    out = {}
    params = node.find("ssv:Parameters", NS)
    for p in (params if params is not None else []):
        name = p.get("name")
        if not name:
            raise SystemFileError(f"{where}: a Parameter without a name")
        typed = [c for c in p if c.tag in (_q("ssv", "Real"), _q("ssv", "Integer"))]
        if len(typed) != 1 or typed[0].get("value") is None:
            raise SystemFileError(f"{where}: parameter {name} needs one Real or Integer value")
        text = typed[0].get("value")
        try:
            # the validation layer's readers: int() and float() also take 4_9 (49)
            out[name] = (parse_integer(text) if typed[0].tag == _q("ssv", "Integer")
                         else parse_number(text))
        except ValueError:
            raise SystemFileError(f"{where}: parameter {name} has a non-numeric value {text!r}") \
                from None
    return out


def read_ssv(path) -> dict[str, float]:
    """A parameter set file: ``{name: value}``."""
    path = Path(path)
    root = _parse(path)
    if root.tag != _q("ssv", "ParameterSet"):
        raise SystemFileError(f"{path}: root element is {root.tag}, not ssv:ParameterSet")
    return _values(root, str(path))


def _bindings(node: ET.Element, base: Path, where: str, path: Path) -> list[tuple[dict, str]]:
    """The parameter bindings of ``node``: ``[(values, source)]`` in file order, ``source``
    the bound .ssv file or ``path`` (the .ssd) for inline values."""
    out = []
    pb = node.find("ssd:ParameterBindings", NS)
    for b in (pb if pb is not None else []):
        src = b.get("source")
        prefix = b.get("prefix", "")
        if src:
            values, origin = read_ssv(base / src), str(base / src)
        else:
            ps = b.find("ssd:ParameterValues/ssv:ParameterSet", NS)
            if ps is None:
                raise SystemFileError(f"{where}: a ParameterBinding with neither source nor values")
            values, origin = _values(ps, where), str(path)
        out.append(({prefix + k: v for k, v in values.items()}, origin))
    return out


CONNECTOR_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary")


def _connectors(node: ET.Element, where: str) -> dict[str, tuple[str, str]]:
    """The connectors a component declares: ``{name: (kind, type)}``."""
    out = {}
    for k in node.findall("ssd:Connectors/ssd:Connector", NS):
        name, kind = k.get("name"), k.get("kind")
        if not name or not kind:
            raise SystemFileError(f"{where}: a Connector needs a name and a kind")
        types = [c.tag.rpartition("}")[2] for c in k if c.tag.rpartition("}")[2]
                 in CONNECTOR_TYPES]
        out[name] = (kind, types[0] if types else "")
    return out


def _rate(node: ET.Element, where: str) -> float | None:
    """The component's own rate (Hz) from its :data:`RATE_ANNOTATION`, or None."""
    found = None
    for a in node.findall("ssd:Annotations/ssc:Annotation", NS):
        if a.get("type") != RATE_ANNOTATION:
            continue
        r = a.find("qt:Rate", NS)
        text = None if r is None else r.get("hz")
        if found is not None or text is None:
            raise SystemFileError(f"{where}: a {RATE_ANNOTATION} annotation needs one "
                                  "<qt:Rate hz=...> and a component one such annotation")
        try:
            found = float(text)
        except ValueError:
            found = float("nan")
        if not (found > 0 and found < float("inf")):
            raise SystemFileError(f"{where}: rate {text!r} Hz: expected a positive number")
    return found


def _rate_annotation(parent: ET.Element, hz: float) -> None:
    anns = parent.find("ssd:Annotations", NS)
    if anns is None:
        anns = ET.SubElement(parent, _q("ssd", "Annotations"))
    a = ET.SubElement(anns, _q("ssc", "Annotation"), type=RATE_ANNOTATION)
    ET.SubElement(a, _q("qt", "Rate"), hz=repr(float(hz)))


def _set_rate(node: ET.Element, hz: float | None) -> None:
    """Replace the rate annotation of the component ``node`` (None: remove it)."""
    for anns in node.findall("ssd:Annotations", NS):
        for a in anns.findall("ssc:Annotation", NS):
            if a.get("type") == RATE_ANNOTATION:
                anns.remove(a)
        if not len(anns):
            node.remove(anns)
    if hz is not None:
        _rate_annotation(node, hz)


def read_ssd(path, parameter_sets=(), fmu_dir=None) -> SystemDesc:
    """Parse a system file (``.ssd``, or the ``SystemStructure.ssd`` of an ``.ssp`` package),
    then apply the ``.ssv`` files in ``parameter_sets`` in order.

    ``fmu_dir``: take every component's FMU from this folder (by file name) instead of the
    path the file gives (e.g. FMUs built elsewhere).

    Raises :class:`SystemFileError` for malformed XML, a missing element or attribute, a
    connection to an unknown component, or a parameter of an unknown component. (Whether the
    FMU files and their variables exist is checked by the master when it loads them.)
    """
    path = Path(path)
    if path.suffix.lower() == ".ssp":
        path = package_ssd(path)
    root = _parse(path)
    if root.tag != _q("ssd", "SystemStructureDescription"):
        raise SystemFileError(
            f"{path}: root element is {root.tag}, not ssd:SystemStructureDescription")
    system = root.find("ssd:System", NS)
    if system is None:
        raise SystemFileError(f"{path}: no ssd:System element")
    comps = []
    files = {path: None}
    for c in system.findall("ssd:Elements/ssd:Component", NS):
        name, src = c.get("name"), c.get("source")
        if not name or not src:
            raise SystemFileError(f"{path}: a Component needs both name and source")
        if any(x.name == name for x in comps):
            raise SystemFileError(f"{path}: component name {name!r} used twice")
        source = Path(fmu_dir) / Path(src).name if fmu_dir else (path.parent / src).resolve()
        where = f"{path} component {name}"
        comp = ComponentDesc(name, source, connectors=_connectors(c, where),
                             rate=_rate(c, where))
        for values, origin in _bindings(c, path.parent, where, path):
            files[Path(origin)] = None
            for k, v in values.items():
                comp.set(k, v, origin)
        comps.append(comp)
    if not comps:
        raise SystemFileError(f"{path}: the system has no components")
    conns = []
    for k in system.findall("ssd:Connections/ssd:Connection", NS):
        ends = tuple(k.get(a) for a in ("startElement", "startConnector", "endElement",
                                        "endConnector"))
        if not all(ends):
            raise SystemFileError(f"{path}: a Connection needs startElement, startConnector, "
                                  f"endElement and endConnector")
        conns.append(ends)
    desc = SystemDesc(system.get("name") or path.stem, path, comps, conns)
    names = {c.name for c in comps}
    for se, sc, ee, ec in conns:
        for el in (se, ee):
            if el not in names:
                raise SystemFileError(f"{path}: connection {se}.{sc} -> {ee}.{ec} names an "
                                      f"unknown component {el!r}")
    for values, origin in _bindings(system, path.parent, f"{path} system", path):
        files[Path(origin)] = None
        desc.apply(values, origin)
    for ps in parameter_sets:
        files[Path(ps)] = None
        desc.apply(read_ssv(ps), str(ps))
    desc.files = list(files)
    return desc


# -- writing -------------------------------------------------------------------------------------
def _param_set(parent: ET.Element, name: str, values: dict[str, float]) -> ET.Element:
    ps = ET.SubElement(parent, _q("ssv", "ParameterSet"), version="1.0", name=name)
    params = ET.SubElement(ps, _q("ssv", "Parameters"))
    for k, v in values.items():
        p = ET.SubElement(params, _q("ssv", "Parameter"), name=k)
        if isinstance(v, int) and not isinstance(v, bool):
            ET.SubElement(p, _q("ssv", "Integer"), value=str(v))
        else:
            ET.SubElement(p, _q("ssv", "Real"), value=repr(float(v)))
    return ps


def ssv_text(name: str, values: dict[str, float]) -> str:
    holder = ET.Element("holder")
    root = _param_set(holder, name, values)
    ET.indent(root)
    return ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"


def ssd_text(name: str, components, connections, bound_ssv: str | None = None,
             default_experiment: tuple[float, float] | None = None,
             rates: dict | None = None) -> str:
    """An .ssd for ``components`` [(name, source, {connector: (kind, type)}, params)] and
    ``connections`` [(se, sc, ee, ec)], optionally binding a system-level .ssv file.
    ``params``: ``{name: value}`` bound inline, or the path of an ``.ssv`` file (relative to
    the .ssd) bound to the component. ``default_experiment``: (start, stop) time in s.
    ``rates``: ``{component: Hz}``, each written as the component's rate annotation."""
    rates = dict(rates or {})
    root = ET.Element(_q("ssd", "SystemStructureDescription"), version="1.0", name=name)
    system = ET.SubElement(root, _q("ssd", "System"), name=name)
    if bound_ssv:
        pb = ET.SubElement(system, _q("ssd", "ParameterBindings"))
        ET.SubElement(pb, _q("ssd", "ParameterBinding"), source=bound_ssv)
    elements = ET.SubElement(system, _q("ssd", "Elements"))
    for cname, source, connectors, params in components:
        c = ET.SubElement(elements, _q("ssd", "Component"), name=cname, source=source,
                          type="application/x-fmu-sharedlibrary")
        cs = ET.SubElement(c, _q("ssd", "Connectors"))
        for conn, (kind, typ) in connectors.items():
            k = ET.SubElement(cs, _q("ssd", "Connector"), name=conn, kind=kind)
            ET.SubElement(k, _q("ssc", typ))
        if isinstance(params, str):  # a parameter set file of this component's
            pb = ET.SubElement(c, _q("ssd", "ParameterBindings"))
            ET.SubElement(pb, _q("ssd", "ParameterBinding"), source=params)
        elif params:
            pb = ET.SubElement(c, _q("ssd", "ParameterBindings"))
            b = ET.SubElement(pb, _q("ssd", "ParameterBinding"))
            pv = ET.SubElement(b, _q("ssd", "ParameterValues"))
            _param_set(pv, f"{cname}-parameters", params)
        if rates.get(cname) is not None:  # Annotations come last in a Component (SSP 1.0)
            _rate_annotation(c, rates[cname])
    conns = ET.SubElement(system, _q("ssd", "Connections")) if connections else None
    for se, sc, ee, ec in connections:  # (an empty Connections element is not SSP 1.0)
        ET.SubElement(conns, _q("ssd", "Connection"), startElement=se, startConnector=sc,
                      endElement=ee, endConnector=ec)
    if default_experiment is not None:
        start, stop = default_experiment
        ET.SubElement(root, _q("ssd", "DefaultExperiment"), startTime=repr(float(start)),
                      stopTime=repr(float(stop)))
    ET.indent(root)
    return ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"


def relocated_ssd_text(path, sources=None, connectors=None, fmu_dir=None,
                       rates=None, renames=None) -> str:
    """The text of the system file ``path`` made to work from any folder: every component's
    ``source`` and every bound ``.ssv`` an absolute path (FMUs from ``fmu_dir`` by file name,
    as :func:`read_ssd` takes them). ``sources`` (``{component: FMU path}``) points those
    components at other FMUs and ``connectors`` (``{component: {name: (kind, type)}}``)
    replaces their Connectors: a block swapped for another FMU (docs/interfaces.md).
    ``rates`` (``{component: Hz}``; None for a component: the base step) replaces those
    components' rate annotations. ``renames`` (``{component: {name in the file: name in the
    new FMU}}``) renames that component's end of its connections: a foreign FMU's own names
    (``quadtrack swap --map``)."""
    path = Path(path)
    sources, connectors = dict(sources or {}), dict(connectors or {})
    rates = dict(rates or {})
    renames = {c: dict(m) for c, m in (renames or {}).items()}
    root = _parse(path)
    system = root.find("ssd:System", NS)
    if system is None:
        raise SystemFileError(f"{path}: no ssd:System element")
    for b in system.iter(_q("ssd", "ParameterBinding")):
        if b.get("source"):
            b.set("source", str((path.parent / b.get("source")).resolve()))
    names = []
    for c in system.findall("ssd:Elements/ssd:Component", NS):
        name, src = c.get("name"), c.get("source") or ""
        names.append(name)
        new = sources.pop(name, None)
        c.set("source", str(Path(new).resolve()) if new is not None else
              str(Path(fmu_dir) / Path(src).name) if fmu_dir else
              str((path.parent / src).resolve()))
        if name in connectors:
            old = c.find("ssd:Connectors", NS)
            index = list(c).index(old) if old is not None else 0
            if old is not None:
                c.remove(old)
            cs = ET.Element(_q("ssd", "Connectors"))
            for conn, (kind, typ) in connectors.pop(name).items():
                k = ET.SubElement(cs, _q("ssd", "Connector"), name=conn, kind=kind)
                ET.SubElement(k, _q("ssc", typ))
            c.insert(index, cs)
        if name in rates:
            _set_rate(c, rates.pop(name))
    for conn in system.iter(_q("ssd", "Connection")):
        for end in ("start", "end"):
            names_of = renames.get(conn.get(f"{end}Element"))
            if names_of and conn.get(f"{end}Connector") in names_of:
                conn.set(f"{end}Connector", names_of[conn.get(f"{end}Connector")])
    unknown = sorted(set(sources) | set(connectors) | set(rates) | (set(renames) - set(names)))
    if unknown:
        raise SystemFileError(f"{path}: no component {', '.join(map(repr, unknown))}; its "
                              f"components: {', '.join(names)}")
    ET.indent(root)
    return ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"
