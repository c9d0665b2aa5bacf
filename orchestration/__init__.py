"""Everything that knows about systems and masters, one concern per subpackage.

* :mod:`.fmi`: FMU files, the one instance driver, the log book, the FMI errors;
* :mod:`.cosim`: systems, the one time grid, the master, the in-process runner, input files,
  results, and :func:`~.cosim.routes.run`, the one entry point of both routes;
* :mod:`.catalog`: the named data (cases, variations, controllers, sensor grades), the shipped
  system files and their short names, and the one generator that writes them;
* :mod:`.analysis`: run figures, tables, plots, the paper report, ``quadtrack reproduce``;
* :mod:`.build`: ``quadtrack build`` (block FMUs, twins, assembled FMUs, staleness);
* :mod:`.campaigns`: Monte-Carlo campaigns on Dask workers;
* :mod:`.linearize`: python-control checks of the loops;
* :mod:`.thirdparty`: foreign FMI tools (libcosim, fmu-manipulation-toolbox, vendor FMUs);
* :mod:`.bench`: the benchmarks (``make bench``);
* :mod:`.commands` and :mod:`.cli`: the ``quadtrack`` command line.

docs/architecture.md lists every module with its one concern.
"""
