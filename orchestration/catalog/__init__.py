"""The named data of quadtrack and the one generator of every shipped system file.

* :mod:`.scenarios`: the paper's cases, variations and controllers, and :class:`Scenario`;
* :mod:`.sensors`: the sensor grades of the sensed systems;
* :mod:`.systems`: the shipped system files, their short names (:func:`shipped`) and the one
  generator that writes them; :func:`load` turns a short name or a path into a System;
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
    parameter_sets,
    sensed_file,
    shipped,
    system_file,
    system_path,
    variation_files,
    write,
)

__all__ = [
    "CASES", "CONTROLLERS", "ESTIMATOR", "FMU_SOURCE", "GRADES", "INITIAL", "SENSOR", "TARGETS",
    "TRUE_SOURCE", "TRUE_TARGET", "VARIATIONS", "Scenario", "all_scenarios", "case_suffix",
    "components", "files", "flat", "grade_file", "is_shipped", "load", "native_all_text",
    "native_system_file", "parameter_path", "parameter_sets", "run_scenario", "scenario",
    "scenario_system", "sensed_file", "sensed_name", "sensed_system", "shipped", "system_file",
    "system_path", "variation_files", "connections_by_name", "write",
]
