"""The shared signal names of the interface contract (docs/interfaces.md), with units.

A connection joins an output and an input of the same name, so these names are the system's
wiring. Every block takes its inputs and outputs from here; a name is never spelled twice.
"""

from __future__ import annotations

from .variables import Signal

_ROWS = (
    ("x", "m", "x, quadrotor position (inertial, z up)"),
    ("y", "m", "y, quadrotor position (inertial, z up)"),
    ("z", "m", "z, quadrotor position (inertial, z up)"),
    ("vx", "m/s", "ẋ, quadrotor velocity"),
    ("vy", "m/s", "ẏ, quadrotor velocity"),
    ("vz", "m/s", "ż, quadrotor velocity"),
    ("phi", "rad", "φ, roll angle"),
    ("theta", "rad", "θ, pitch angle"),
    ("psi", "rad", "ψ, yaw angle"),
    ("phi_dot", "rad/s", "φ̇, roll rate (Euler-angle rate)"),
    ("theta_dot", "rad/s", "θ̇, pitch rate (Euler-angle rate)"),
    ("psi_dot", "rad/s", "ψ̇, yaw rate (Euler-angle rate)"),
    ("target_x", "m", "x_d, target position"),
    ("target_y", "m", "y_d, target position"),
    ("target_z", "m", "z_d, target position"),
    ("target_vx", "m/s", "V_d x, target velocity"),
    ("target_vy", "m/s", "V_d y, target velocity"),
    ("target_vz", "m/s", "V_d z, target velocity"),
    ("target_ax", "m/s2", "a_d x, target acceleration"),
    ("target_ay", "m/s2", "a_d y, target acceleration"),
    ("target_az", "m/s2", "a_d z, target acceleration"),
    ("U1", "N", "U1, total thrust"),
    ("U2", "N.m", "U2, generalized roll torque"),
    ("U3", "N.m", "U3, generalized pitch torque"),
    ("U4", "N.m", "U4, generalized yaw torque"),
    ("phi_d", "rad", "φd, roll reference"),
    ("theta_d", "rad", "θd, pitch reference"),
    ("psi_d", "rad", "ψd, yaw reference"),
    ("U1_applied", "N", "U1 the rotors applied at the end of the last step"),
    ("U2_applied", "N.m", "U2 the rotors applied at the end of the last step"),
    ("U3_applied", "N.m", "U3 the rotors applied at the end of the last step"),
    ("U4_applied", "N.m", "U4 the rotors applied at the end of the last step"),
    ("saturated", "1", "1: a rotor command was clamped to [0, ω_max²] over the last step"),
    ("d1_x", "N", "d1 x, translational disturbance force"),
    ("d1_y", "N", "d1 y, translational disturbance force"),
    ("d1_z", "N", "d1 z, translational disturbance force"),
    ("d2_phi", "rad/s2", "d2 φ, rotational disturbance (angular accel.; torque if d2_mode=1)"),
    ("d2_theta", "rad/s2", "d2 θ, rotational disturbance (angular accel.; torque if d2_mode=1)"),
    ("d2_psi", "rad/s2", "d2 ψ, rotational disturbance (angular accel.; torque if d2_mode=1)"),
    ("meas_x", "m", "measured target x (held between samples)"),
    ("meas_y", "m", "measured target y (held between samples)"),
    ("meas_z", "m", "measured target z (held between samples)"),
    ("meas_valid", "1", "1: the held measurement is valid; 0: none yet, or a dropout"),
    ("meas_age", "s", "time since the held measurement (or dropout) was sampled"),
    ("est_var_x", "m2", "estimated variance of target_x"),
    ("est_var_y", "m2", "estimated variance of target_y"),
    ("est_var_z", "m2", "estimated variance of target_z"),
    ("est_var_vx", "m2/s2", "estimated variance of target_vx"),
    ("est_var_vy", "m2/s2", "estimated variance of target_vy"),
    ("est_var_vz", "m2/s2", "estimated variance of target_vz"),
    ("est_var_ax", "m2/s4", "estimated variance of target_ax"),
    ("est_var_ay", "m2/s4", "estimated variance of target_ay"),
    ("est_var_az", "m2/s4", "estimated variance of target_az"),
)

SIGNALS: dict[str, Signal] = {n: Signal(n, u, d) for n, u, d in _ROWS}

STATE = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot")
POSITION_STATE = STATE[:6]
ATTITUDE_STATE = STATE[6:]
TARGET = tuple(f"target_{q}" for q in ("x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az"))
THRUST_TORQUES = ("U1", "U2", "U3", "U4")
#: what the plant's actuators made of THRUST_TORQUES (plant/quadrotor.py, ``actuation``)
APPLIED = ("U1_applied", "U2_applied", "U3_applied", "U4_applied", "saturated")
ATTITUDE_REFERENCE = ("phi_d", "theta_d", "psi_d")
MEASUREMENT = ("meas_x", "meas_y", "meas_z", "meas_valid", "meas_age")
ESTIMATE_VARIANCE = tuple(f"est_var_{q}" for q in ("x", "y", "z", "vx", "vy", "vz", "ax", "ay",
                                                   "az"))
DISTURBANCE = ("d1_x", "d1_y", "d1_z", "d2_phi", "d2_theta", "d2_psi")


def take(*names: str) -> tuple[Signal, ...]:
    """The contract signals named ``names``, in that order."""
    return tuple(SIGNALS[n] for n in names)
