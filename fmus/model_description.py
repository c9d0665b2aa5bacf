"""The modelDescription.xml of a block FMU, FMI 2.0 or 3.0, completed from its Block: units,
ranges, descriptions, variabilities (fixed or tunable) and the model structure, which pythonfmu
and pythonfmu3 cannot write. The Python FMUs (fmus/build.py) and the native twins
(fmus/native/build.py) share it, so names, causalities and attributes are the same in both
sets, and in both FMI versions."""

from __future__ import annotations

import xml.etree.ElementTree as ET


# -- modelDescription post-processing -----------------------------------------------------------
def _unit_name(unit: str) -> str:
    return unit if unit not in ("", "1") else ""


#: FMI 3.0's independent variable, which every FMI 3.0 FMU must declare (right after the
#: block's own variables): its name (fmus/fmi3.py registers it), description and unit, for the
#: Python FMUs here and for the native twins (fmus/native/build.py)
TIME_NAME = "time"
TIME_DESCRIPTION = "simulation time (the independent variable)"
TIME_UNIT = "s"


def describe_time(sv) -> None:
    """Give the FMI 3.0 element ``sv`` of the independent variable its description and unit."""
    sv.set("description", TIME_DESCRIPTION)
    sv.set("unit", TIME_UNIT)


def rewrite_model_description(xml_text: bytes, block) -> bytes:
    """Add units, min/max, descriptions, variabilities (fixed or tunable, from each
    :class:`~quadtrack.contract.variables.Parameter`) and the model structure that pythonfmu
    (FMI 2.0) or pythonfmu3 (FMI 3.0, by the ``fmiVersion`` of ``xml_text``) cannot write. The
    same values either way; where they go follows the version (FMI 2.0: on the type element
    ``<Real>`` of a ``<ScalarVariable>``, dependencies by index; FMI 3.0: on the variable
    element ``<Float64>``, dependencies by value reference)."""
    root = ET.fromstring(xml_text)
    fmi3 = root.get("fmiVersion", "").startswith("3.")
    params = {p.name: p for p in block.parameters}
    signals = {s.name: s for s in (*block.inputs, *block.outputs)}
    calculated = {s.name: s for s, _ in block.calculated}
    any_tunable = any(p.tunable for p in block.parameters)
    units = {_unit_name(v.unit) for v in (*params.values(), *signals.values(),
                                          *calculated.values())} - {""}
    mv = root.find("ModelVariables")
    index = {}  # name -> what ModelStructure refers to it by
    for i, sv in enumerate(list(mv) if fmi3 else mv.findall("ScalarVariable"), start=1):
        name = sv.get("name")
        index[name] = sv.get("valueReference") if fmi3 else str(i)
        if fmi3 and sv.get("causality") == "independent":
            describe_time(sv)
            units.add(TIME_UNIT)
            continue
        info = params.get(name) or signals.get(name) or calculated.get(name)
        if info is None:
            continue
        sv.set("description", info.description)
        p = params.get(name)
        if p is not None:
            sv.set("variability", "tunable" if p.tunable else "fixed")
        elif name in calculated:  # follows the parameters it is computed from
            sv.set("variability", "tunable" if any_tunable else "fixed")
        typ = _value_element(sv, fmi3)
        real = typ.tag in ("Real", "Float64")
        if p is not None:
            # exact decimal of the default (pythonfmu writes %.16g: 9.8 -> 9.800000000000001)
            typ.set("start", repr(float(p.default)) if real else str(int(p.default)))
            if not real and p.choices is None:  # a counted integer (a seed): its range
                for key, bound in (("min", p.min), ("max", p.max)):
                    if bound is not None:
                        typ.set(key, str(int(bound)))
        if not real:
            continue
        if sv.get("causality") == "output":
            # computed at the end of initialization from parameters and inputs
            sv.set("initial", "calculated")
            typ.attrib.pop("start", None)
        if _unit_name(info.unit):
            typ.set("unit", info.unit)
        if p is not None:
            if p.min is not None:
                typ.set("min", repr(float(p.min)))
            if p.max is not None:
                typ.set("max", repr(float(p.max)))
    # UnitDefinitions goes right after the interface element (FMI 2.0 and 3.0 order:
    # CoSimulation, UnitDefinitions, TypeDefinitions, LogCategories, DefaultExperiment, ...)
    for old in root.findall("UnitDefinitions"):
        root.remove(old)
    if units:
        ud = ET.Element("UnitDefinitions")
        for u in sorted(units):
            ET.SubElement(ud, "Unit", name=u)
        children = list(root)
        pos = next(i for i, c in enumerate(children) if c.tag == "CoSimulation") + 1
        root.insert(pos, ud)
    _model_structure(root.find("ModelStructure"), block, index, fmi3)
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def _value_element(sv, fmi3: bool):
    """The element that holds a variable's start, unit and range: FMI 3.0 the variable itself,
    FMI 2.0 its type element (``<Real>``, ``<Integer>``)."""
    if fmi3:
        return sv
    typ = sv.find("Real")
    return typ if typ is not None else sv.find("Integer")


def _model_structure(ms, block, index, fmi3: bool) -> None:
    """Rewrite ``ms`` (ModelStructure): the outputs with the inputs they depend on (all of
    them for a block with direct feedthrough, none otherwise), then the initial unknowns
    (outputs and calculated parameters). ``index``: name -> index (FMI 2.0) or value
    reference (FMI 3.0)."""
    for child in list(ms):
        ms.remove(child)
    inputs = " ".join(index[s.name] for s in block.inputs)
    deps = inputs if block.direct_feedthrough else ""
    unknowns = [s.name for s in block.outputs] + [s.name for s, _ in block.calculated]
    unknowns.sort(key=lambda n: int(index[n]))
    if fmi3:
        for s in block.outputs:
            ET.SubElement(ms, "Output", valueReference=index[s.name], dependencies=deps)
        for n in unknowns:
            ET.SubElement(ms, "InitialUnknown", valueReference=index[n])
        return
    outs = ET.SubElement(ms, "Outputs")
    for s in block.outputs:
        ET.SubElement(outs, "Unknown", index=index[s.name], dependencies=deps)
    init = ET.SubElement(ms, "InitialUnknowns")
    for n in unknowns:
        ET.SubElement(init, "Unknown", index=index[n])
