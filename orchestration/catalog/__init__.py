"""The named data of quadtrack and the one generator of every shipped system file.

* :mod:`.scenarios`: the paper's cases, variations and controllers, and :class:`Scenario`;
* :mod:`.sensors`: the sensor grades of the sensed systems;
* :mod:`.systems`: the shipped system files, their short names (:func:`shipped`) and the one
  generator that writes them; :func:`load` turns a short name or a path into a System;
* :mod:`.specs`: the shipped campaign specs by short name (:func:`shipped_specs`);
* :mod:`.runs`: :func:`run_scenario`, a scenario on either route.
"""

from .runs import run_scenario, scenario_system
from .scenarios import (
    CASES,
    CONTROLLERS,
    INITIAL,
    TARGETS,
    VARIATIONS,
    Scenario,
    all_scenarios,
    scenario,
)
from .sensors import ESTIMATOR, GRADES, SENSOR, TRUE_SOURCE, TRUE_TARGET, sensed_name, sensed_system
from .specs import default_out, shipped_specs, spec_line, spec_lines, spec_path
from .systems import (
    FMU_SOURCE,
    case_suffix,
    components,
    connections_by_name,
    files,
    flat,
    grade_file,
    is_shipped,
    load,
    native_all_text,
    native_system_file,
    parameter_path,
    parameter_set_lines,
    parameter_sets,
    sensed_file,
    shipped,
    swap,
    system_file,
    system_path,
    variation_files,
    write,
)

__all__ = [
    "CASES", "CONTROLLERS", "ESTIMATOR", "FMU_SOURCE", "GRADES", "INITIAL", "SENSOR", "TARGETS",
    "TRUE_SOURCE", "TRUE_TARGET", "VARIATIONS", "Scenario", "all_scenarios", "case_suffix",
    "components", "files", "flat", "grade_file", "is_shipped", "load", "native_all_text",
    "native_system_file", "parameter_path", "parameter_set_lines", "parameter_sets",
    "run_scenario", "scenario", "scenario_system", "sensed_file", "sensed_name", "sensed_system",
    "shipped", "shipped_specs", "swap", "spec_line", "spec_lines", "spec_path", "system_file",
    "system_path", "variation_files", "connections_by_name", "default_out", "write",
]
