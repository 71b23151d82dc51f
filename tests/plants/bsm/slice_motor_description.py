"""The slice-motor plant of ``magbearing.plants.bsm.model`` written as a sympy description
(``magbearing.symbolic``), for the test that the builder reproduces the hand-written plant:
the 9 states, 3 inputs and 7 outputs in the same order, the parameters of ``BSMParams``
(with the drive constants k_T = (phases / 2) pole_pairs psi_pm and k_E = pole_pairs psi_pm
as expressions), and one angle-locked disturbance at each location (force with the
amplitude growing with (omega / omega_ref)^2, current and measurement switched on over
[t_on, t_off)), whose values are parameters too.

The values are those of the shipped set ``huettner2005_assumed`` and of the disturbances of
``DISTURBANCES`` below, which the test gives the hand-written model.
"""

import math

import sympy as sp

from magbearing.symbolic import Description

d = Description("slice_motor", title="Bearingless slice motor (Huettner et al. 2005), 9 states")
inf = math.inf

mass = d.parameter("mass", unit="kg", value=0.10, low=1e-6, high=1e3, note="rotor mass")
k_s = d.parameter("k_s", unit="N/m", value=1.0e4, low=0.0, high=1e9, note="negative stiffness")
c_s = d.parameter("c_s", unit="1", value=0.3, low=0.0, high=0.999, note="angle coupling")
k_i = d.parameter("k_i", unit="N/A", value=1.5, low=1e-9, high=1e6, note="force-current factor")
R = d.parameter("R", unit="ohm", value=1.5, low=1e-9, high=1e6, note="bearing coil")
L = d.parameter("L", unit="H", value=2.0e-3, low=1e-12, high=1e3, note="bearing coil")
R_A = d.parameter("R_A", unit="ohm", value=1.0, low=1e-9, high=1e6, note="drive coil")
L_A = d.parameter("L_A", unit="H", value=1.5e-3, low=1e-12, high=1e3, note="drive coil")
psi_pm = d.parameter("psi_pm", unit="V s", value=0.01, low=1e-9, high=1e3, note="PM flux")
phases = d.parameter("phases", unit="1", value=2, low=1, high=12, note="drive phases")
pole_pairs = d.parameter("pole_pairs", unit="1", value=1, low=1, high=16, note="pole pairs")
inertia = d.parameter("inertia", unit="kg m^2", value=2.0e-5, low=1e-12, high=1e3,
                      note="polar moment")
k_load = d.parameter("k_load", unit="N m s^2", value=1.2e-7, low=0.0, high=1e3,
                     note="pump load T_L = k_load omega |omega|")
clearance = d.parameter("clearance", unit="m", value=5.0e-4, low=1e-9, high=0.01,
                        note="backup clearance")

DISTURBANCES = {   # location -> (harmonic, amplitude, phase, speed_squared, omega_ref, t_on, t_off)
    "force": (1, 0.05, 0.3, True, 300.0, 0.0, inf),
    "current": (2, 0.1, -0.2, False, 300.0, 0.01, 0.5),
    "measurement": (3, 1e-6, 1.0, False, 300.0, 0.0, 0.02),
}
UNITS = {"force": "N", "current": "A", "measurement": "m"}
dist = {}
for loc, (h, a, ph, _sq, w_ref, t_on, t_off) in DISTURBANCES.items():
    dist[loc] = {
        "k": d.parameter(f"{loc}_harmonic", unit="1", value=h, low=0, high=100, note="harmonic"),
        "a": d.parameter(f"{loc}_amplitude", unit=UNITS[loc], value=a, note="amplitude"),
        "phase": d.parameter(f"{loc}_phase", unit="rad", value=ph, note="phase"),
        "w_ref": d.parameter(f"{loc}_omega_ref", unit="rad/s", value=w_ref, low=1e-9,
                             note="reference speed of a speed-squared amplitude"),
        "t_on": d.parameter(f"{loc}_t_on", unit="s", value=t_on, note="switched on at"),
        "t_off": d.parameter(f"{loc}_t_off", unit="s", value=min(t_off, 1e9), note="off at"),
    }

i_x = d.state("i_x", unit="A")
i_y = d.state("i_y", unit="A")
i_m = d.state("i_m", unit="A")
x = d.state("x", unit="m")
y = d.state("y", unit="m")
phi = d.state("phi", unit="rad")
v_x = d.state("v_x", unit="m/s")
v_y = d.state("v_y", unit="m/s")
omega = d.state("omega", unit="rad/s")
u_x = d.input("u_x", unit="V", low=-24.0, high=24.0)
u_y = d.input("u_y", unit="V", low=-24.0, high=24.0)
u_m = d.input("u_m", unit="V", low=-24.0, high=24.0)
t = d.time


def vector(loc: str):
    """The disturbance at ``loc`` as (x, y) components, zero outside [t_on, t_off)."""
    q = dist[loc]
    amp = q["a"] * ((omega / q["w_ref"]) ** 2 if DISTURBANCES[loc][3] else 1)
    ang = q["k"] * phi + q["phase"]
    on = sp.And(t >= q["t_on"], t < q["t_off"])
    return (sp.Piecewise((amp * sp.cos(ang), on), (0, True)),
            sp.Piecewise((amp * sp.sin(ang), on), (0, True)))


f_x, f_y = vector("force")
c_x, c_y = vector("current")
m_x, m_y = vector("measurement")
c2, s2 = sp.cos(2 * phi), sp.sin(2 * phi)
k_torque = sp.Rational(1, 2) * phases * pole_pairs * psi_pm
k_emf = pole_pairs * psi_pm

d.rhs(i_x, (u_x - R * i_x - k_i * v_x) / L)
d.rhs(i_y, (u_y - R * i_y - k_i * v_y) / L)
d.rhs(i_m, (u_m - R_A * i_m - k_emf * omega) / L_A)
d.rhs(x, v_x)
d.rhs(y, v_y)
d.rhs(phi, omega)
d.rhs(v_x, (k_i * (i_x + c_x) + k_s * ((1 + c_s * c2) * x + c_s * s2 * y) + f_x) / mass)
d.rhs(v_y, (k_i * (i_y + c_y) + k_s * (c_s * s2 * x + (1 - c_s * c2) * y) + f_y) / mass)
d.rhs(omega, (k_torque * i_m - k_load * omega * sp.Abs(omega)) / inertia)

d.output("i_x", i_x, unit="A")
d.output("i_y", i_y, unit="A")
d.output("i_m", i_m, unit="A")
d.output("x", x + m_x, unit="m")
d.output("y", y + m_y, unit="m")
d.output("phi", phi - 2 * sp.pi * sp.floor(phi / (2 * sp.pi)), unit="rad")
d.output("omega", omega, unit="rad/s")
d.event("touchdown", clearance - sp.sqrt(x ** 2 + y ** 2), status="touchdown")

DESCRIPTION = d
