"""Industrial rigid rotor on two radial and one axial active magnetic bearing (5 DOF),
built from the symbolic description ``description.py`` (see docs/amb_rotor.md)."""
