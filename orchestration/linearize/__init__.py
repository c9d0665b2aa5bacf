"""Linearized inner- and outer-loop checks with python-control (``quadtrack linearize``).

What is linearized (docs/linearization.md has the reasoning and the measured tables):

* **Attitude loop.** The plant's rotational dynamics
  (:func:`quadtrack.plant.quadrotor.derivatives`) and the *linear part* of the STSM
  controller: the command filter, λ and k4, with the switching terms removed (k1 = k2 = k3 =
  0, so the super-twisting integral v stays 0 and is not a state). Both are ``control.nlsys``
  systems whose update and output functions call the model
  code itself; ``control.linearize`` does the rest. The controller's state equation is the
  derivative at dt = 0 of its own step :meth:`quadtrack.controllers.stsm.STSM.advance`, taken
  exactly by a complex step, so no equation of the controller is written here a second time.
* **Loop broken at the torque input**, one channel at a time (the other two closed):
  L_i(s) = −(controller · plant) from the torque U_{i+1} injected at the plant back to the
  controller's U_{i+1}, so that 1 + L_i = 0 is the closed-loop characteristic equation.
* **Position loop** with the attitude loop ideal (Θ = Θd instantly): APF&PC
  (:class:`quadtrack.controllers.apfpc.APFPC`) + the translational part of ``derivatives`` with the
  commanded attitude, linearized about ρ = ρd. Passivity of its drive system (eq. 19, u → e_v)
  is certified with the paper's storage function ½|e_v|²; ``control.ispassive`` (needs cvxopt)
  is run as well when cvxopt is installed.
* **The plant FMU itself**, through FMI only (:func:`blackbox_jacobian`): a discrete-time Jacobian
  of one communication step by central differences around a saved FMU state, compared with
  the linearization of plant/.
* **Linear vs nonlinear**: 0.05 rad attitude steps through the STSM and plant FMUs (or the
  Python models) in the master's fixed-step Gauss-Seidel loop (:func:`attitude_step_run`),
  against the linear prediction.

The package, one concern per module: ``systems`` (constants, the nonlinear systems built from
the model functions, operating points), ``attitude`` (inner loop, step runs through the
master's :class:`~quadtrack.orchestration.master.Cosimulation`), ``position`` (outer loop),
``jacobian`` (the plant FMU's one-step Jacobian through FMI), ``analysis`` (everything together),
``render`` (tables, figures, Markdown) and ``cli`` (``quadtrack linearize``, the report hook).

Units: SI; angles in rad, rates in rad/s, torques in N·m, frequencies in rad/s, times in s.
State order of the attitude loop: ``phi theta psi phi_dot theta_dot psi_dot`` (plant) then
``f_phi f_theta f_psi fd_phi fd_theta fd_psi`` (the filtered reference Θf and its rate).
"""

from __future__ import annotations

import importlib

# name -> submodule: the package imports python-control and the models only when a name is
# first used (``quadtrack``'s parser takes cli.add_arguments without that cost)
_WHERE = {
    "ATTITUDE_REFERENCE": "systems",
    "ATTITUDE_STATE": "systems",
    "AXES": "systems",
    "AXIS_LABEL": "systems",
    "AttitudeAnalysis": "attitude",
    "AttitudePoint": "systems",
    "AxisResult": "attitude",
    "DEFAULT_FMU_DIR": "paths",
    "DEFAULT_OUTDIR": "paths",
    "FIGURES": "render",
    "FILTER_STATES": "systems",
    "INERTIA_SCALES": "systems",
    "Jacobian": "jacobian",
    "JacobianCase": "jacobian",
    "Linearization": "analysis",
    "OMEGA": "attitude",
    "PLANT_INPUTS": "systems",
    "PSI_HOVER": "systems",
    "PositionAnalysis": "position",
    "RATES": "systems",
    "ReachingCase": "analysis",
    "START_NAMES": "jacobian",
    "START_STATE": "jacobian",
    "STATE": "systems",
    "STEP_AMPLITUDE": "systems",
    "SWITCHING": "systems",
    "StepCase": "analysis",
    "StepMetrics": "attitude",
    "StepRun": "attitude",
    "THRUST_TORQUES": "systems",
    "TITLE": "render",
    "TORQUES": "systems",
    "VARIATION_STYLE": "render",
    "add_arguments": "cli",
    "analytic_discrete": "jacobian",
    "analytic_rk4": "jacobian",
    "analyze": "analysis",
    "analyze_attitude": "attitude",
    "analyze_position": "position",
    "attitude_loop": "systems",
    "attitude_plant": "systems",
    "attitude_step_run": "attitude",
    "attitude_tables": "render",
    "blackbox_jacobian": "jacobian",
    "broken_loop": "attitude",
    "drive_system": "systems",
    "fmu_jacobian_cases": "jacobian",
    "ground_point": "systems",
    "hover_point": "systems",
    "inertia_table": "render",
    "jacobian_cases": "jacobian",
    "jacobian_table": "render",
    "linear_step": "attitude",
    "linearize_attitude": "attitude",
    "linearize_sampled": "attitude",
    "loop_margins": "attitude",
    "main": "cli",
    "markdown": "render",
    "model_jacobian": "jacobian",
    "plant_system": "systems",
    "plot_bode": "render",
    "plot_position_poles": "render",
    "plot_pzmap": "render",
    "plot_reaching": "render",
    "plot_steps": "render",
    "position_loop": "systems",
    "position_table": "render",
    "predicted_error_poles": "attitude",
    "python_jacobian_cases": "jacobian",
    "reaching_table": "render",
    "relative_error": "jacobian",
    "report_section": "cli",
    "run": "cli",
    "sampled_attitude_loop": "systems",
    "sampled_table": "render",
    "settle_time": "attitude",
    "step_metrics": "attitude",
    "step_table": "render",
    "stsm_linear_part": "systems",
    "two_component_system": "attitude",
    "write_figures": "render",
}

__all__ = sorted(_WHERE)


def __getattr__(name: str):
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__():
    return __all__
