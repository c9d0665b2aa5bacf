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
master's :class:`~quadtrack.orchestration.cosim.Cosimulation`), ``position`` (outer loop),
``jacobian`` (the plant FMU's one-step Jacobian through FMI), ``analysis`` (everything together),
``render`` (tables, figures, Markdown) and ``cli`` (``quadtrack linearize``, the report hook).

Units: SI; angles in rad, rates in rad/s, torques in N·m, frequencies in rad/s, times in s.
State order of the attitude loop: ``phi theta psi phi_dot theta_dot psi_dot`` (plant) then
``f_phi f_theta f_psi fd_phi fd_theta fd_psi`` (the filtered reference Θf and its rate).
"""

from __future__ import annotations

from quadtrack import lazy

#: the submodules, searched in this order for a name first used: the package imports
#: python-control, the models and the tools only then (``quadtrack``'s parser imports it)
_MODULES = ("paths", "systems", "attitude", "position", "jacobian", "analysis", "render", "cli")


__getattr__ = lazy.face(__name__, _MODULES, globals())


