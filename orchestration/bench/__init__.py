"""The benchmarks (``make bench``): figures printed, never asserted.

One entry, ``python -m quadtrack.orchestration.bench [NAME ...]``, runs them in this order (all
by default); ``python -m quadtrack.orchestration.bench.NAME --help`` shows one's own options:

* :mod:`.routes`: the PC&STSM ground scenario on the in-process route, through our master and
  through the assembled FMU, and the cost of one step of each block FMU;
* :mod:`.native`: the native plant against the Python plant;
* :mod:`.twins`: every route over the native twins, down to the models linked directly;
* :mod:`.instructions`: what one communication step costs each route in instructions
  (callgrind), the figure the load does not change;
* :mod:`.campaigns`: campaign throughput on Dask workers;
* :mod:`.requirements`: what checking STL requirements adds to a campaign run;
* :mod:`.batch`: world-steps per second per core of the batched runner, the floor and the
  kernel over the twins;
* :mod:`.inputs`: what reading an ``--input-file`` costs in memory and time (and against
  another checkout, ``--other``);
* :mod:`.signals`: how long ``falsify`` on a local Dask cluster takes to end after a SIGTERM
  (and against another checkout, ``--other``);
* :mod:`.divergence`: the aerial divergence sweep of docs/model.md §3.9 (ideal and real
  actuators, with and without APF&PC's limits).

Run only when named (``make bench-study``, or by its name), since they take long:
:mod:`.study`, the memory of a 10^6-sample campaign and the 100 000-set paired study of
robustness.toml; :mod:`.install`, the install's size, the core against the full set of extras
(it installs from the package index).

Run by their modules: :mod:`.reproducible`, every FMU built twice and compared byte for byte;
:mod:`.recheck`, what ``--recheck-files`` finds on a campaign folder of yours with this
checkout's files, and how long it takes.
"""

BENCHMARKS = ("routes", "native", "twins", "instructions", "campaigns", "requirements",
              "batch", "inputs", "signals", "divergence")
#: run only when named (long)
ON_REQUEST = ("study", "install")
