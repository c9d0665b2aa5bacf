"""The named data of quadtrack and the one generator of every shipped system file.

* :mod:`.scenarios`: the paper's cases, variations and controllers, and :class:`Scenario`;
* :mod:`.sensors`: the sensor grades of the sensed systems;
* :mod:`.systems`: the shipped system files, their short names (:func:`shipped`) and the one
  generator that writes them; :func:`load` turns a short name or a path into a System;
* :mod:`.specs`: the shipped campaign specs by short name (:func:`shipped_specs`);
* :mod:`.runs`: :func:`run_scenario`, a scenario on either route.
"""

from quadtrack import lazy

#: the submodules, searched in this order for a name first used, so that importing the package
#: costs nothing and the in-process route never loads the FMI layer (fmpy)
_MODULES = ("scenarios", "sensors", "specs", "systems", "runs")


__getattr__ = lazy.face(__name__, _MODULES, globals())


def __dir__():
    return sorted(set(globals()) | set(__all__))


__all__ = [
    "CASES", "CONTROLLERS", "ESTIMATOR", "FMU_SOURCE", "GRADES", "INITIAL", "SENSOR", "TARGETS",
    "TRUE_SOURCE", "TRUE_TARGET", "VARIATIONS", "Scenario", "all_scenarios", "case_suffix",
    "components", "files", "flat", "fmi3_text", "grade_file", "is_shipped", "load",
    "native_all_text", "native_system_file", "parameter_path", "parameter_set_lines",
    "parameter_sets", "run_scenario", "scenario", "scenario_system", "sensed_file",
    "sensed_name", "sensed_system", "shipped", "shipped_specs", "swap", "spec_line",
    "spec_lines", "spec_path", "system_file", "system_path", "variation_files",
    "connections_by_name", "default_out", "write",
]
