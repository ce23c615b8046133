"""Unit factors to SI, used only at the edges (readers and writers).

Every quantity inside mfdopt is SI. Readers multiply by these factors; writers
divide. Factors are exact by definition (NIST SP 811).
"""

from __future__ import annotations

INCH = 0.0254  # [m]
FOOT = 0.3048  # [m]
LBF = 4.4482216152605  # [N]
KIP = 1000.0 * LBF  # [N]
PSI = LBF / INCH**2  # [Pa], 6894.757...
G0 = 9.80665  # standard gravity [m/s^2]

#: factor to SI for each unit suffix a column name may carry
LENGTH = {"m": 1.0, "mm": 1e-3, "cm": 1e-2, "in": INCH}
FORCE = {"N": 1.0, "kN": 1e3, "kip": KIP, "lbf": LBF}
PRESSURE = {"Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "psi": PSI}
VELOCITY = {"m_s": 1.0, "mm_s": 1e-3, "in_s": INCH}
TIME = {"s": 1.0, "ms": 1e-3}
ACCELERATION = {"m_s2": 1.0, "cm_s2": 1e-2, "g": G0, "in_s2": INCH}
