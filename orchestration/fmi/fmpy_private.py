"""fmpy's private API, in one place: what the driver needs that fmpy has no public name for.

* ``FMU2Slave._functions`` (``FMU3Slave._functions``): the raw ctypes function table (fmpy's
  public methods build ctypes arrays on every call, too slow for the master's loop);
* ``FMU2Slave._log_fmi_args``: fmpy's formatting of one FMI call for a call logger (the same
  lines as ``fmpy simulate --fmi-logging``);
* ``copy.copy`` of an ``FMU2Slave``: an instance over an already loaded library (its
  constructor loads the library again).

Checked against the fmpy versions in :data:`CHECKED_FMPY`; tests/test_layout.py
(test_fmpy_private_api_is_in_one_module) fails on any other, so an upgrade of fmpy starts here.
"""

from __future__ import annotations

import copy
import ctypes

from fmpy.fmi2 import FMU2Slave

#: the fmpy versions this module was checked against (pyproject.toml pins one of them)
CHECKED_FMPY = ("0.3.32",)


def instance_slave(library: FMU2Slave, name: str, fmi_logger=None) -> FMU2Slave:
    """A new FMU2Slave for one instance over ``library``'s loaded library and function table:
    its own instance name, call logger and (after instantiate) component."""
    slave = copy.copy(library)
    slave.instanceName, slave.fmiCallLogger = name, fmi_logger
    return slave


def functions(slave: FMU2Slave) -> dict:
    """``{FMI function name: ctypes function}`` of ``slave``'s library."""
    return dict(slave._functions)

def logged(slave: FMU2Slave, name: str, fn, call_fn=None):
    """``fn`` (a raw FMI function of ``slave``; ``call_fn``, another pointer to it, is what is
    called if given) that reports each call to slave's call logger."""
    call_fn = call_fn or fn

    def call(*args):
        res = call_fn(*args)
        shown = args
        if len(args) in (4, 5) and isinstance(args[3], ctypes.POINTER(ctypes.c_double)):
            # the master passes a bare pointer into its buffer: show all nvr values
            values = (ctypes.c_double * args[2]).from_address(ctypes.addressof(args[3].contents))
            shown = (*args[:3], values)
        slave._log_fmi_args(name, fn.argnames, fn.argtypes, shown, fn.restype, res)
        return res
    return call
