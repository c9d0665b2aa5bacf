"""The modelDescription.xml of a block FMU, completed from its Block: units, ranges,
descriptions, variabilities (fixed or tunable) and the model structure, which pythonfmu cannot
write. The Python FMUs (fmus/build.py) and the native twins (fmus/native/build.py) share it, so
names, causalities and attributes are the same in both sets."""

from __future__ import annotations

import xml.etree.ElementTree as ET


# -- modelDescription post-processing -----------------------------------------------------------
def _unit_name(unit: str) -> str:
    return unit if unit not in ("", "1") else ""


def rewrite_model_description(xml_text: bytes, block) -> bytes:
    """Add units, min/max, descriptions, variabilities (fixed or tunable, from each
    :class:`~quadtrack.contract.variables.Parameter`) and the model structure that pythonfmu cannot
    write."""
    root = ET.fromstring(xml_text)
    params = {p.name: p for p in block.parameters}
    signals = {s.name: s for s in (*block.inputs, *block.outputs)}
    calculated = {s.name: s for s, _ in block.calculated}
    any_tunable = any(p.tunable for p in block.parameters)
    units = sorted({_unit_name(v.unit) for v in (*params.values(), *signals.values(),
                                                    *calculated.values())} - {""})
    mv = root.find("ModelVariables")
    index = {}
    for i, sv in enumerate(mv.findall("ScalarVariable"), start=1):
        name = sv.get("name")
        index[name] = i
        info = params.get(name) or signals.get(name) or calculated.get(name)
        if info is None:
            continue
        sv.set("description", info.description)
        p = params.get(name)
        if p is not None:
            sv.set("variability", "tunable" if p.tunable else "fixed")
        elif name in calculated:  # follows the parameters it is computed from
            sv.set("variability", "tunable" if any_tunable else "fixed")
        if p is not None:
            # exact decimal of the default (pythonfmu writes %.16g: 9.8 -> 9.800000000000001)
            typ = sv.find("Integer") if p.kind == "Integer" else sv.find("Real")
            typ.set("start", str(int(p.default)) if p.kind == "Integer" else repr(float(p.default)))
            if p.kind == "Integer" and p.choices is None:  # a counted integer (a seed): its range
                for key, bound in (("min", p.min), ("max", p.max)):
                    if bound is not None:
                        typ.set(key, str(int(bound)))
        typ = sv.find("Real")
        if typ is None:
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
    # UnitDefinitions goes before ModelVariables (after LogCategories / DefaultExperiment order:
    # CoSimulation, UnitDefinitions, TypeDefinitions, LogCategories, DefaultExperiment, ...)
    if units:
        ud = ET.Element("UnitDefinitions")
        for u in units:
            ET.SubElement(ud, "Unit", name=u)
        children = list(root)
        pos = next(i for i, c in enumerate(children) if c.tag == "CoSimulation") + 1
        root.insert(pos, ud)
    ms = root.find("ModelStructure")
    for child in list(ms):
        ms.remove(child)
    in_idx = " ".join(str(index[s.name]) for s in block.inputs)
    deps = in_idx if block.direct_feedthrough else ""
    outs = ET.SubElement(ms, "Outputs")
    for s in block.outputs:
        ET.SubElement(outs, "Unknown", index=str(index[s.name]), dependencies=deps)
    init = ET.SubElement(ms, "InitialUnknowns")
    unknowns = [s.name for s in block.outputs] + [s.name for s, _ in block.calculated]
    for n in sorted(unknowns, key=lambda n: index[n]):
        ET.SubElement(init, "Unknown", index=str(index[n]))
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)
