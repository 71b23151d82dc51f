"""One end of a horizontal shaft held by a differential pair of electromagnets (one axis,
vertical): the shaft end's displacement x (up positive), its speed v and the control
current i_c of the amplifier, commanded by i_ref. Every value is assumed, chosen as typical
of a small industrial radial bearing and argued in its note.

Force of the pair (top magnet pulls up, bottom magnet pulls down; bias i0, control i_c;
a coil carries no negative current, so beyond |i_c| = i0 one coil alone conducts):

    F = k [max(i0 + i_c, 0)^2 / (g0 - x)^2 - max(i0 - i_c, 0)^2 / (g0 + x)^2]

About x = 0 with the control current i_c0 that carries the weight, F = k_s x + k_i i_c
with k_i = 4 k i0 / g0^2 and k_s = 4 k (i0^2 + i_c0^2) / g0^3 (a negative stiffness). The
PID gains below place the poles of the PD loop (amplifier and derivative filter ignored)
at s^2 + 2 zeta w s + w^2: kp = (m w^2 + k_s) / k_i, kd = 2 zeta w m / k_i, ki = kp / T_i,
tf = 1 / (10 w); the sampled loop with the amplifier is checked when the case is built.
"""

import sympy as sp

from magbearing.symbolic import Description

d = Description("shaft_end", title="Shaft end on a differential pair of electromagnets (1 axis)")

M, K_MAG, G0, I0 = 1.5, 2.6e-6, 0.5e-3, 1.0
m = d.parameter("m", unit="kg", value=M, low=0.01, high=100.0,
                note="assumed: the share of a 3 kg rotor's weight carried by this bearing")
k = d.parameter("k", unit="N m^2/A^2", value=K_MAG, low=1e-9, high=1e-3,
                note="assumed: mu0 N^2 A cos(alpha) / 4 with 300 turns, 1 cm^2 poles, alpha = 0.39 rad")
g0 = d.parameter("g0", unit="m", value=G0, low=1e-4, high=5e-3,
                 note="assumed: nominal air gap, typical of radial AMBs (0.3-1 mm)")
i0 = d.parameter("i0", unit="A", value=I0, low=0.0, high=20.0,
                 note="assumed: bias current, half the amplifier's 2 A")
w_a = d.parameter("w_a", unit="rad/s", value=3000.0, low=10.0, high=1e6,
                  note="assumed: current-amplifier bandwidth (about 480 Hz)")
grav = d.parameter("grav", unit="m/s^2", value=9.81, low=0.0, high=100.0,
                   note="standard gravity (rounded)")
c_b = d.parameter("c_b", unit="m", value=0.25e-3, low=1e-5, high=5e-3,
                  note="assumed: radial clearance of the backup bearing, half the air gap")

x = d.state("x", unit="m", initial=-0.25e-3 + 1e-6, doc="displacement, up positive")
v = d.state("v", unit="m/s", initial=0.0, doc="speed, up positive")
i_c = d.state("i_c", unit="A", initial=0.0, doc="control current")
i_ref = d.input("i_ref", unit="A", low=-2.0, high=2.0, doc="control-current command")

force = k * (sp.Max(i0 + i_c, 0) ** 2 / (g0 - x) ** 2 - sp.Max(i0 - i_c, 0) ** 2 / (g0 + x) ** 2)
d.rhs(x, v)
d.rhs(v, force / m - grav)
d.rhs(i_c, w_a * (i_ref - i_c))
d.output("position", x, unit="m", low=-0.5e-3, high=0.5e-3)
d.output("current", i_c, unit="A", low=-2.5, high=2.5)
d.event("backup bearing contact", c_b - sp.Abs(x), status="touchdown")
d.operating_point(states={x: 0.0, v: 0.0}, inputs={i_ref: None})

# PD poles at w = 600 rad/s, zeta = 0.7 about the operating point (see the module text)
W, ZETA, T_I = 600.0, 0.7, 0.05
I_C0 = M * 9.81 * G0 ** 2 / (4 * K_MAG * I0)
K_I = 4 * K_MAG * I0 / G0 ** 2
K_S = 4 * K_MAG * (I0 ** 2 + I_C0 ** 2) / G0 ** 3
KP = (M * W ** 2 + K_S) / K_I
d.loop(output="position", input="i_ref", kp=KP, ki=KP / T_I, kd=2 * ZETA * W * M / K_I,
       tf=1 / (10 * W), setpoint=0.0)

DESCRIPTION = d
