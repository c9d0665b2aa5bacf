"""Co-simulation: systems, the one time grid, the master, the in-process runner, and results.

* :mod:`.ssp`: reading ``.ssd``/``.ssv`` files, and the one writer of system files;
* :mod:`.system`: :class:`System`, a system checked before it runs;
* :mod:`.schedule`: the Gauss-Seidel and Jacobi schemes and the causal order;
* :mod:`.grid`: the one time grid of both routes;
* :mod:`.master`: :class:`Cosimulation`, the one stepping loop over FMUs, and :func:`simulate`;
* :mod:`.inprocess`: the same schedule on the model objects, without FMI;
* :mod:`.run`: :func:`run`, the one entry point both routes go through;
* :mod:`.inputs`: input files (CSV) that drive unconnected inputs;
* :mod:`.stop`: stopping a run between two steps (signals);
* :mod:`.results`: :class:`Results` and the partial file's name;
* :mod:`.output`: output targets, checked before a run and written safely (atomically, or
  in place for a device, FIFO or socket);
* :mod:`.validate`: the one validation layer (values, input tables, limits of every run);
* :mod:`.errors`: the run errors.
"""

from .errors import GridError, Interrupted, MasterError, SimulationError
from .grid import MAX_RECORD_BYTES, check_record_size, grid_time, is_recorded, time_grid
from .inputs import InputFile, InputFileError
from .master import MAX_RETRIES, Cosimulation, simulate
from .output import file_problem, folder_problem, is_stream, save_figure, write_atomic, write_text
from .results import Results, partial_path
from .run import ROUTES, Models, check_route, run
from .schedule import MODES, causal_order, check_mode
from .ssp import ComponentDesc, SystemDesc, SystemFileError, read_ssd, read_ssv
from .stop import StopRequest, stop_on_signals
from .system import Component, System
from .validate import LIMITS, Limit, LimitError, Limits, check_run

__all__ = [
    "LIMITS", "Limit", "LimitError", "Limits", "check_run", "file_problem", "folder_problem",
    "is_stream", "save_figure", "write_text",
    "MAX_RECORD_BYTES", "MAX_RETRIES", "MODES", "ROUTES", "Component", "ComponentDesc",
    "Cosimulation", "GridError", "InputFile", "InputFileError", "Interrupted", "MasterError",
    "Models", "Results", "SimulationError", "StopRequest", "System", "SystemDesc",
    "SystemFileError", "causal_order", "check_mode", "check_record_size", "check_route",
    "grid_time", "is_recorded", "partial_path", "read_ssd", "read_ssv", "run",
    "simulate", "stop_on_signals", "time_grid", "write_atomic",
]
