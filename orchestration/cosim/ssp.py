"""SSP 1.0 system structure files: read ``.ssd`` (components, connections, parameter bindings)
and ``.ssv`` (parameter sets), and write the ones the repository keeps.

A system file names each component's FMU (``source``, relative to the .ssd), its parameter
values (inline ``ssv:ParameterValues`` or a bound ``.ssv`` file) and its connections. The
systems the repository generates (orchestration/catalog/systems.py) connect by name: each input
to the output of the same contract name (contract/signals.py). The format itself, and so the
reader here, takes any connection from an output to an input of the same type; that is how a
third-party block with its own port names is wired in (``pcstsm-pid.ssd``). Swapping a block
whose ports follow the contract means editing its component's ``source`` only."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

from quadtrack.contract.errors import UsageError

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
for _p, _u in NS.items():
    ET.register_namespace(_p, _u)


class SystemFileError(UsageError):
    """A system or parameter file is malformed or refers to something that does not exist."""


@dataclass
class ComponentDesc:
    name: str
    source: Path
    parameters: dict[str, float] = field(default_factory=dict)


@dataclass
class SystemDesc:
    """A parsed system: components in file order, connections as
    ``(start_element, start_connector, end_element, end_connector)``."""

    name: str
    path: Path | None
    components: list[ComponentDesc]
    connections: list[tuple[str, str, str, str]]

    def component(self, name: str) -> ComponentDesc:
        for c in self.components:
            if c.name == name:
                return c
        raise SystemFileError(f"system {self.name} has no component {name!r}")

    def apply(self, values: dict[str, float]) -> None:
        """Apply ``{"Component.parameter": value}`` on top of the bound values."""
        for key, value in values.items():
            comp, sep, param = key.partition(".")
            if not sep or not param:
                raise SystemFileError(f"parameter {key!r}: expected 'Component.parameter'")
            self.component(comp).parameters[param] = value


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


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
            out[name] = int(text) if typed[0].tag == _q("ssv", "Integer") else float(text)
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


def _bindings(node: ET.Element, base: Path, where: str) -> dict[str, float]:
    out = {}
    pb = node.find("ssd:ParameterBindings", NS)
    for b in (pb if pb is not None else []):
        src = b.get("source")
        prefix = b.get("prefix", "")
        if src:
            values = read_ssv(base / src)
        else:
            ps = b.find("ssd:ParameterValues/ssv:ParameterSet", NS)
            if ps is None:
                raise SystemFileError(f"{where}: a ParameterBinding with neither source nor values")
            values = _values(ps, where)
        out.update({prefix + k: v for k, v in values.items()})
    return out


def read_ssd(path, parameter_sets=(), fmu_dir=None) -> SystemDesc:
    """Parse a system file, then apply the ``.ssv`` files in ``parameter_sets`` in order.

    ``fmu_dir``: take every component's FMU from this folder (by file name) instead of the
    path the file gives (e.g. FMUs built elsewhere).

    Raises :class:`SystemFileError` for malformed XML, a missing element or attribute, a
    connection to an unknown component, or a parameter of an unknown component. (Whether the
    FMU files and their variables exist is checked by the master when it loads them.)
    """
    path = Path(path)
    root = _parse(path)
    if root.tag != _q("ssd", "SystemStructureDescription"):
        raise SystemFileError(
            f"{path}: root element is {root.tag}, not ssd:SystemStructureDescription")
    system = root.find("ssd:System", NS)
    if system is None:
        raise SystemFileError(f"{path}: no ssd:System element")
    comps = []
    for c in system.findall("ssd:Elements/ssd:Component", NS):
        name, src = c.get("name"), c.get("source")
        if not name or not src:
            raise SystemFileError(f"{path}: a Component needs both name and source")
        if any(x.name == name for x in comps):
            raise SystemFileError(f"{path}: component name {name!r} used twice")
        source = Path(fmu_dir) / Path(src).name if fmu_dir else (path.parent / src).resolve()
        comps.append(ComponentDesc(name, source,
                                   _bindings(c, path.parent, f"{path} component {name}")))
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
    desc.apply(_bindings(system, path.parent, f"{path} system"))
    for ps in parameter_sets:
        desc.apply(read_ssv(ps))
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


def ssd_text(name: str, components, connections, bound_ssv: str | None = None) -> str:
    """An .ssd for ``components`` [(name, source, {connector: (kind, type)}, params)] and
    ``connections`` [(se, sc, ee, ec)], optionally binding a system-level .ssv file."""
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
        if params:
            pb = ET.SubElement(c, _q("ssd", "ParameterBindings"))
            b = ET.SubElement(pb, _q("ssd", "ParameterBinding"))
            pv = ET.SubElement(b, _q("ssd", "ParameterValues"))
            _param_set(pv, f"{cname}-parameters", params)
    conns = ET.SubElement(system, _q("ssd", "Connections"))
    for se, sc, ee, ec in connections:
        ET.SubElement(conns, _q("ssd", "Connection"), startElement=se, startConnector=sc,
                      endElement=ee, endConnector=ec)
    ET.indent(root)
    return ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"


def relocated_ssd_text(path, sources=None, connectors=None, fmu_dir=None) -> str:
    """The text of the system file ``path`` made to work from any folder: every component's
    ``source`` and every bound ``.ssv`` an absolute path (FMUs from ``fmu_dir`` by file name,
    as :func:`read_ssd` takes them). ``sources`` (``{component: FMU path}``) points those
    components at other FMUs and ``connectors`` (``{component: {name: (kind, type)}}``)
    replaces their Connectors: a block swapped for another FMU (docs/interfaces.md)."""
    path = Path(path)
    sources, connectors = dict(sources or {}), dict(connectors or {})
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
    unknown = sorted(set(sources) | set(connectors))
    if unknown:
        raise SystemFileError(f"{path}: no component {', '.join(map(repr, unknown))}; its "
                              f"components: {', '.join(names)}")
    ET.indent(root)
    return ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"
