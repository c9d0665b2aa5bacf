"""One run as a user asks for it: :class:`RunRequest`, built the same way by the CLI
(``quadtrack simulate``) and the Python API (``quadtrack.simulate``) and handed to the master.

Both ask for the same things of a loaded :class:`~.system.System`: the columns to record
(contract names or ``Component.variable``), the inputs that drive unconnected inputs (a CSV
file or a table), the warning for inputs that nothing drives, each column's unit and, on
request, every column named ``Component.variable``. Written here once, so the two cannot
drift apart.
"""

from __future__ import annotations

from dataclasses import dataclass

from .inputs import InputFile
from .master import MAX_RETRIES, simulate
from .results import Results
from .system import System
from .validate import Limits


@dataclass
class RunRequest:
    """A checked run of ``system`` from ``start_time`` to ``stop_time`` (s) at the fixed step
    ``step`` (s), recording each ``output_interval`` (s; None: every step) in ``mode``."""

    system: System
    stop_time: float
    step: float = 1e-3
    output_interval: float | None = None
    mode: str = "gauss-seidel"
    start_time: float = 0.0
    outputs: list[str] | None = None  #: the columns recorded (None: every output)
    inputs: InputFile | None = None  #: what drives unconnected inputs
    max_retries: int = MAX_RETRIES  #: Discard-and-halve retries of a step
    limits: Limits | None = None  #: the documented limits (None: the defaults)
    qualified_names: bool = False  #: name every column ``Component.variable``
    rates: dict | None = None  #: ``{component: Hz}`` over the .ssd's (a multi-rate system)

    @classmethod
    def of(cls, system: System, stop_time: float, *, output_variables=None, input_file=None,
           input_table=None, max_retries: int | None = None, limits: Limits | None = None,
           rates=None, rates_source: str = "rates", **run) -> RunRequest:
        """The request for ``system``: ``output_variables`` (names; empty or None: every
        output), the inputs from ``input_file`` (a CSV path) or ``input_table`` (``(names,
        rows)``, a ``time`` column first), ``rates`` (``{component: Hz}``, named
        ``rates_source`` in errors); ``run``: the other fields. UsageError for an unknown
        output, a bad input or a bad rate, before anything runs."""
        system.rate_multiples(run.get("step", cls.step), rates, rates_source)
        outputs = system.columns_for(output_variables) if output_variables else None
        inputs = None
        if input_file:
            inputs = InputFile.read(input_file, system, limits)
        elif input_table is not None:
            inputs = InputFile.from_table(*input_table, system)
        retries = MAX_RETRIES if max_retries is None else max_retries
        return cls(system, stop_time, outputs=outputs, inputs=inputs, max_retries=retries,
                   limits=limits, rates=dict(rates) if rates else None, **run)

    def unbound_warning(self) -> str | None:
        """The warning for the system's inputs that neither a connection, a start value nor
        the inputs drive, or None."""
        return self.system.unbound_warning(self.inputs.targets if self.inputs else ())

    def run(self, **master) -> Results:
        """Run it through the master (``master``: its other options: ``progress``, ``stop``,
        ``echo_level``, ``fmi_logger``); the results in contract names, each column's unit
        in ``meta["units"]``. MasterError (with the partial results) for a failed run."""
        options = dict(master)
        if self.outputs is not None:
            options["outputs"] = self.outputs
        if self.inputs is not None:
            options["inputs"] = self.inputs
        if self.rates:
            options["rates"] = self.rates
        res = simulate(self.system, self.stop_time, self.step, self.output_interval, self.mode,
                       self.start_time, max_retries=self.max_retries, limits=self.limits,
                       **options)
        res.meta["units"] = self.system.units()
        return res

    def named(self, res: Results) -> Results:
        """``res`` with its columns named as asked: ``Component.variable`` with
        ``qualified_names``, else as they are."""
        if not self.qualified_names:
            return res
        names = self.system.qualified_names()
        meta = dict(res.meta)
        if "units" in meta:
            meta["units"] = {names.get(n, n): u for n, u in meta["units"].items()}
        return Results([names.get(n, n) for n in res.names], res.data, meta=meta)
