"""Build the native QuadrotorPlant FMU: ``python -m fmus.native.build [-d DIR]``.

Writes ``DIR/QuadrotorPlantC.fmu`` (default ``fmus/build/``): ``fmus/native/quadrotor_plant.c``
compiled with gcc against the FMI 2.0 headers fmpy ships (``fmpy/c-code``), as
``binaries/<platform>/QuadrotorPlantC.so``, with the sources under ``sources/``.

Nothing of the contract is written twice. From ``plant.quadrotor.QUADROTOR_PLANT`` this module
generates

* ``quadrotor_plant_vars.h``: value references, names, kinds, defaults, ranges (and their
  wording, ``Parameter.bounds_text()``) and the GUID, which the C code reads;
* ``modelDescription.xml``: a skeleton in the shape pythonfmu writes, passed through the same
  ``fmus.build.rewrite_model_description`` as the Python FMUs, so names, causalities, units,
  start values, min/max, descriptions and ModelStructure are those of ``QuadrotorPlant.fmu``.

The value references are the variables' positions in the Block (parameters, inputs, outputs).
The build is deterministic: the GUID is a hash of the C source, the header and the XML.

The system file that uses it, ``orchestration/systems/pcstsm-native.ssd``, is generated with
the others by ``python -m orchestration.systems`` (fmus/ knows no systems).
"""

from __future__ import annotations

import argparse
import hashlib
import math
import shutil
import subprocess
import sys
import tempfile
import uuid
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from fmus.build import BUILD_DIR
from plant.quadrotor import HALF_PI, QUADROTOR_PLANT

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
SOURCE = HERE / "quadrotor_plant.c"
HEADER = "quadrotor_plant_vars.h"
MODEL_IDENTIFIER = "QuadrotorPlantC"
BLOCK = QUADROTOR_PLANT

#: gcc flags. -ffp-contract=off: no fused multiply-add, so every product and sum is rounded as
#: in Python (results bit for bit equal to plant/quadrotor.py); no -ffast-math for the same
#: reason. -fvisibility=hidden: only the FMI functions (FMI2_Export) are exported.
CFLAGS = ["-std=c99", "-O2", "-fPIC", "-ffp-contract=off", "-fno-fast-math",
          "-fvisibility=hidden", "-Wall", "-Wextra", "-pedantic"]
LDFLAGS = ["-shared", "-Wl,-z,defs", "-lm"]

PLACEHOLDER = "@GUID@"
KINDS = ("QT_PARAM_REAL", "QT_PARAM_INTEGER", "QT_INPUT", "QT_OUTPUT")


def variables(block=BLOCK) -> list[tuple[int, str, str, float, object]]:
    """``(value reference, name, kind, start, Parameter or Signal)`` in Block order."""
    rows = []
    for p in block.parameters:
        kind = "QT_PARAM_INTEGER" if p.kind == "Integer" else "QT_PARAM_REAL"
        rows.append((len(rows), p.name, kind, float(p.default), p))
    if block.calculated:
        raise ValueError(f"{block.name}: calculated parameters are not supported here")
    for s in block.inputs:
        rows.append((len(rows), s.name, "QT_INPUT", float(s.start), s))
    for s in block.outputs:
        rows.append((len(rows), s.name, "QT_OUTPUT", 0.0, s))
    for _, name, _, _, _ in rows:
        if not (name.isascii() and name.isidentifier()):
            raise ValueError(f"{block.name}: variable name {name!r} is not a C identifier")
    return rows


def _c_double(x: float) -> str:
    if not math.isfinite(x):
        raise ValueError(f"{x!r} is not a finite C constant")
    return repr(float(x))  # shortest round-trip decimal: the compiler reads back the same double


def _c_string(text: str) -> str:
    if not text.isascii() or any(c in text for c in '"\\\n'):
        raise ValueError(f"{text!r} cannot be a plain C string literal")
    return f'"{text}"'


def _array(ctype: str, name: str, items) -> str:
    items = list(items)
    return f"static const {ctype} {name}[QT_NVR] = {{\n    " + ",\n    ".join(items) + "\n};"


def header_text(guid: str = PLACEHOLDER, block=BLOCK) -> str:
    """The C header the FMU source includes, generated from the Block."""
    rows = variables(block)
    params = [r for r in rows if r[2].startswith("QT_PARAM")]
    ins = [r for r in rows if r[2] == "QT_INPUT"]
    outs = [r for r in rows if r[2] == "QT_OUTPUT"]
    if [r[0] for r in ins] != list(range(ins[0][0], ins[0][0] + len(ins))) or \
            [r[0] for r in outs] != list(range(outs[0][0], outs[0][0] + len(outs))):
        raise ValueError("inputs and outputs must have consecutive value references")
    maxchoices = max([len(p[4].choices or ()) for p in params] + [1])

    def param(r, attr, default="0"):
        p = r[4] if r[2].startswith("QT_PARAM") else None
        return attr(p) if p is not None else default

    def bound_arrays(end):
        """QT_HAS_<END>, QT_<END>, QT_<END>_OPEN for ``end`` in (min, max)."""
        def value(p):
            return getattr(p, end)

        tag = end.upper()
        return (
            _array("int", f"QT_HAS_{tag}", (param(r, lambda p: str(int(value(p) is not None)))
                                           for r in rows)),
            _array("double", f"QT_{tag}", (param(r, lambda p: _c_double(
                value(p) if value(p) is not None else 0.0), "0.0") for r in rows)),
            _array("int", f"QT_{tag}_OPEN", (param(r, lambda p: str(int(getattr(p, end + "_open"))))
                                            for r in rows)),
        )

    def choices(r):
        return list(r[4].choices or ()) if r[2] == "QT_PARAM_INTEGER" else []

    lines = [
        f"/* generated by fmus/native/build.py from the {block.name} Block"
        " (plant/quadrotor.py): do not edit */",
        "#ifndef QUADROTOR_PLANT_VARS_H",
        "#define QUADROTOR_PLANT_VARS_H",
        "",
        f"#define QT_MODEL_IDENTIFIER {_c_string(MODEL_IDENTIFIER)}",
        f"#define QT_BLOCK_NAME {_c_string(block.name)}",
        f"#define QT_GUID {_c_string(guid)}",
        f"#define QT_HALF_PI {_c_double(HALF_PI)}",
        f"#define QT_NVR {len(rows)}",
        f"#define QT_INPUT_FIRST {ins[0][0]}",
        f"#define QT_NINPUTS {len(ins)}",
        f"#define QT_OUTPUT_FIRST {outs[0][0]}",
        f"#define QT_NOUTPUTS {len(outs)}",
        f"#define QT_MAXCHOICES {maxchoices}",
        "",
        "enum { " + ", ".join(KINDS) + " };",
        "",
    ]
    lines += [f"#define VR_{name} {vr}" for vr, name, _, _, _ in rows]
    lines += [
        "",
        _array("char *const", "QT_NAME", (_c_string(r[1]) for r in rows)),
        _array("int", "QT_KIND", (r[2] for r in rows)),
        _array("double", "QT_START", (_c_double(r[3]) for r in rows)),
        *(a for end in ("min", "max") for a in bound_arrays(end)),
        _array("char *const", "QT_BOUNDS", (param(r, lambda p: _c_string(p.bounds_text()),
                                                  '""') for r in rows)),
        _array("int", "QT_NCHOICES", (param(r, lambda p: str(len(p.choices or ())))
                                      for r in rows)),
        "static const int QT_CHOICES[QT_NVR][QT_MAXCHOICES] = {\n    "
        + ",\n    ".join("{" + ", ".join(str(int(k)) for k in (choices(r) or [0])) + "}"
                         for r in rows)
        + "\n};",
        "",
        "#endif",
        "",
    ]
    return "\n".join(lines)


def _skeleton(guid: str, block=BLOCK) -> bytes:
    """modelDescription.xml as pythonfmu would write it for this Block (before the rewrite)."""
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": block.name, "guid": guid,
        "description": f"{block.description} (native C, model identifier {MODEL_IDENTIFIER})",
        "generationTool": "quadtrack fmus/native/build.py (gcc)",
        "variableNamingConvention": "structured", "author": "quadtrack", "license": "MIT",
    })
    cs = ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": MODEL_IDENTIFIER, "needsExecutionTool": "false",
        "canHandleVariableCommunicationStepSize": "true", "canInterpolateInputs": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true", "canNotUseMemoryManagementFunctions": "true",
        "providesDirectionalDerivative": "false",
    })
    src = ET.SubElement(cs, "SourceFiles")
    ET.SubElement(src, "File", name=SOURCE.name)
    cats = ET.SubElement(root, "LogCategories")
    for status in ("Warning", "Discard", "Error", "Fatal"):
        ET.SubElement(cats, "Category", name=f"logStatus{status}",
                      description=f"Log messages with fmi2{status} status.")
    ET.SubElement(cats, "Category", name="logAll", description="Log all messages.")
    mv = ET.SubElement(root, "ModelVariables")
    for vr, name, kind, start, _ in variables(block):
        attrs = {"name": name, "valueReference": str(vr)}
        if kind.startswith("QT_PARAM"):
            attrs.update(causality="parameter", variability="fixed")
        elif kind == "QT_INPUT":
            attrs.update(causality="input", variability="continuous")
        else:
            attrs.update(causality="output", variability="continuous", initial="calculated")
        sv = ET.SubElement(mv, "ScalarVariable", attrs)
        if kind == "QT_PARAM_INTEGER":
            ET.SubElement(sv, "Integer", start=str(int(start)))
        elif kind == "QT_OUTPUT":
            ET.SubElement(sv, "Real")
        else:  # pythonfmu's format; the rewrite replaces the parameters' with exact decimals
            ET.SubElement(sv, "Real", start=f"{start:.16g}")
    ET.SubElement(root, "ModelStructure")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def model_description(guid: str = PLACEHOLDER, block=BLOCK) -> bytes:
    """The FMU's modelDescription.xml: the skeleton through fmus.build's rewrite."""
    from fmus.build import rewrite_model_description

    return rewrite_model_description(_skeleton(guid, block), block)


def guid_of(block=BLOCK) -> str:
    """A GUID that changes exactly when the C source, the header or the XML change."""
    h = hashlib.sha256(SOURCE.read_bytes())
    h.update(header_text(PLACEHOLDER, block).encode())
    h.update(model_description(PLACEHOLDER, block))
    return "{" + str(uuid.UUID(bytes=h.digest()[:16], version=5)) + "}"


def fmi_headers() -> Path:
    """fmpy's copy of the FMI 2.0 headers (fmi2Functions.h, fmi2FunctionTypes.h, ...)."""
    import fmpy

    d = Path(fmpy.__file__).resolve().parent / "c-code"
    if not (d / "fmi2Functions.h").is_file():
        raise FileNotFoundError(f"no fmi2Functions.h in {d} (fmpy installation?)")
    return d


def platform() -> str:
    """The FMI 2.0 binaries folder of this machine (``linux64`` on x86-64 Linux)."""
    import fmpy

    return fmpy.platform


def compile_library(src_dir: Path, out: Path, cc: str = "gcc") -> None:
    """Compile ``src_dir/quadrotor_plant.c`` (next to the generated header) into ``out``."""
    cmd = [cc, *CFLAGS, f"-I{src_dir}", f"-I{fmi_headers()}", "-o", str(out),
           str(src_dir / SOURCE.name), *LDFLAGS]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"compiling the native plant failed:\n$ {' '.join(cmd)}\n"
                           f"{proc.stdout}{proc.stderr}")
    if proc.stderr.strip():  # warnings: show them, they are bugs to fix
        print(proc.stderr, file=sys.stderr)


def build(dest: Path = BUILD_DIR, cc: str = "gcc") -> Path:
    """Write ``dest/QuadrotorPlantC.fmu``; returns its path."""
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    guid = guid_of()
    header = header_text(guid)
    md = model_description(guid)
    lib_name = f"{MODEL_IDENTIFIER}.so"
    fmu = dest / f"{MODEL_IDENTIFIER}.fmu"
    with tempfile.TemporaryDirectory(prefix="quadtrack_native_") as t:
        tmp = Path(t)
        shutil.copy2(SOURCE, tmp / SOURCE.name)
        (tmp / HEADER).write_text(header)
        compile_library(tmp, tmp / lib_name, cc)
        part = fmu.with_suffix(".fmu.part")
        with zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("modelDescription.xml", md)
            z.write(tmp / lib_name, f"binaries/{platform()}/{lib_name}")
            z.write(tmp / SOURCE.name, f"sources/{SOURCE.name}")
            z.write(tmp / HEADER, f"sources/{HEADER}")
        part.replace(fmu)
    return fmu


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m fmus.native.build",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("-d", "--dest", type=Path, default=BUILD_DIR, help="output folder")
    ap.add_argument("--cc", default="gcc", help="C compiler (default gcc)")
    args = ap.parse_args(argv)
    path = build(args.dest, args.cc)
    print(f"built {path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
