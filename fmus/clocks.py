"""The input clock of the clocked FMI 3.0 controllers, written once: its name, the parameter
that holds its interval and the attributes both carry in the modelDescription.

A clocked controller (``<Block>C3Clocked.fmu``, fmus/native/build.py) is the block's FMI 3.0
twin with one time-based input clock ``tick``: its inputs and outputs are clocked by it
(``clocks="<vr of tick>"``, variability discrete), and its model steps once per activation,
over the clock's interval, inside ``fmi3UpdateDiscreteStates`` (docs/fmus.md, "Clocked FMI
3.0 controllers"). The interval is the fixed parameter :data:`INTERVAL` (s). The clock is
declared ``intervalVariability="fixed"`` without ``intervalDecimal``: FMI 3.0 (its table of
clock types, modelica/fmi-standard docs/2_2_common_mechanisms.adoc) reserves ``constant``
for an interval written in the modelDescription, which no parameter may change; a fixed
clock's interval may follow fixed parameters and is read by the importer with
``fmi3GetIntervalDecimal`` in Initialization Mode.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

from quadtrack.contract.variables import Parameter

#: the clock variable's name and description
CLOCK_NAME = "tick"
CLOCK_DESCRIPTION = ("input clock of the controller: each activation is one step of the "
                     "controller over the interval T_tick (inputs sampled, outputs updated)")

#: the interval's default: the paper's controllers run at the 1 kHz of the plant's step (1 ms,
#: docs/model.md); a slower controller is one parameter away
DEFAULT_INTERVAL = 1e-3

#: the clock's interval (s): a fixed parameter of the clocked FMU, checked as any parameter
INTERVAL = Parameter("T_tick", DEFAULT_INTERVAL, "s",
                     "interval of the input clock tick: the controller's sampling period",
                     min=0.0, min_open=True, tag="S")

#: the clock's shift (s) after the start time: its first activation is at the start time
SHIFT = 0.0

#: the modelDescription attributes of the clock (FMI 3.0 ``<Clock>``)
CLOCK_ATTRIBUTES = {"causality": "input", "variability": "discrete",
                    "intervalVariability": "fixed"}

#: the refusal of a call that would set the clock's interval or shift, or read them as
#: fractions (after ``<call>: ``; as C text)
FIXED_WORDS = ("the clock's interval is the parameter T_tick and its shift 0 (read them with "
               "fmi3GetIntervalDecimal and fmi3GetShiftDecimal)")

#: the suffix of a clocked variant: the twin's model identifier (``<Block>C3Clocked``), the
#: Python FMU's file name (``<Block>3Clocked.fmu``)
SUFFIX = "Clocked"

#: the line of an instantiation without event mode (``{fmu}``: the same controller without a
#: clock), which the twin's glue and the Python FMU's front both log (as C text)
NO_EVENT_MODE = ("the FMU has clocks, so FMI 3.0 requires eventModeUsed=true (an importer "
                 "without event mode runs {fmu}, the same controller without a clock)")

#: the blocks with a clocked variant: the paper's controllers (the sensor and the estimator
#: have sampling of their own, docs/model.md)
BLOCKS = ("APFPCPositionController", "STSMAttitudeController", "SMC2Controller")


def add_clock(root: ET.Element, interval_vr: int, clock_vr: int) -> None:
    """Make ``root``, the FMI 3.0 modelDescription of a controller without a clock (its
    native twin's, ``<Block>C3``, or its Python FMU's, ``<Block>3``), that of its clocked
    variant, in place: event mode in ``CoSimulation``; the interval parameter :data:`INTERVAL`
    (value reference ``interval_vr``) and the clock :data:`CLOCK_NAME` (``clock_vr``) after
    the other variables; every input and output discrete and clocked by it; no clocked output
    among the ``InitialUnknown`` (fmpy validate's rule: a clocked output is none)."""
    root.find("CoSimulation").set("hasEventMode", "true")
    mv = root.find("ModelVariables")
    clocked = set()
    for v in mv:
        if v.get("causality") in ("input", "output"):
            v.set("variability", "discrete")
            v.set("clocks", str(clock_vr))
            if v.get("causality") == "output":
                clocked.add(v.get("valueReference"))
    p = INTERVAL
    ET.SubElement(mv, "Float64", name=p.name, valueReference=str(interval_vr),
                  description=p.description, causality="parameter", variability="fixed",
                  unit=p.unit, start=repr(float(p.default)), min=repr(float(p.min)))
    ET.SubElement(mv, "Clock", name=CLOCK_NAME, valueReference=str(clock_vr),
                  description=CLOCK_DESCRIPTION, **CLOCK_ATTRIBUTES)
    ms = root.find("ModelStructure")
    for u in ms.findall("InitialUnknown"):
        if u.get("valueReference") in clocked:
            ms.remove(u)
