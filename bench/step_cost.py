"""Where one engine sub-step's work goes: CasADi instruction counts by component.

For the two cases of ``bench/simulation.py`` (at its 20 ms step), the
instruction count of the sub-step Function (:func:`mfdopt.simulate.graph.substep_function`)
with the measure accumulators, without them, and of the bare building
(no devices: the exact linear update and the recorded accelerations). The
difference between the last two is the devices with their coupling (the
predictor and corrector products and the device steps). Counts, not times:
they do not depend on the machine's load. An instruction is not a unit of
time: an exponential, square root, hyperbolic tangent or division costs
tens of multiplications, so these are counted apart (``transcendental``:
``exp``, ``expm1``, ``log``, ``sqrt``, ``tanh``, ``pow`` and divisions), and so are
``fmin``/``fmax`` (``minmax``): in the generated C each is a call into libm,
where a select (``if_else``) is a few inline instructions. (CasADi's own
one-line helpers, ``sq``, ``fabs`` and the ``expm1`` wrapper, are inlined
since :data:`mfdopt.simulate.graph.NATIVE_FLAGS`; ``exp``, ``expm1``, ``tanh``
and ``log`` stay libm calls, ``sqrt`` is an instruction.)
"""

from __future__ import annotations

import argparse
import json
import sys

import casadi as ca

from mfdopt.simulate import graph
from simulation import make_case

SLOW = {getattr(ca, f"OP_{k}") for k in ("EXP", "EXPM1", "LOG", "SQRT", "TANH", "POW", "DIV",
                                         "CONSTPOW")}


MINMAX = {ca.OP_FMIN, ca.OP_FMAX}


def slow_ops(f) -> int:
    """Transcendental operations and divisions of an SX Function."""
    return sum(f.instruction_id(k) in SLOW for k in range(f.n_instructions()))


def minmax_ops(f) -> int:
    """``fmin`` and ``fmax`` operations of an SX Function (libm calls in the generated C)."""
    return sum(f.instruction_id(k) in MINMAX for k in range(f.n_instructions()))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object last")
    args = ap.parse_args(argv)
    out = {}
    for case in ("short_elcentro", "tall_wind"):
        st, bare, *_ = make_case(case, True)
        fs = [graph.substep_function(s, 0.02, float("inf"), m)[0]
              for s, m in ((st, True), (st, False), (bare, False))]
        full, nomeas, b = (f.n_instructions() for f in fs)
        tf, tn, tb = (slow_ops(f) for f in fs)
        mf, mn, mb = (minmax_ops(f) for f in fs)
        n2 = 2 * st.n
        out[case] = {"substep": full, "measures": full - nomeas, "devices_and_coupling":
                     nomeas - b, "bare_building": b, "dense_state_update": 2 * n2 * n2,
                     "transcendental": {"substep": tf, "measures": tf - tn,
                                        "devices_and_coupling": tn - tb, "bare_building": tb},
                     "minmax": {"substep": mf, "measures": mf - mn,
                                "devices_and_coupling": mn - mb, "bare_building": mb},
                     "devices": st.n_nonlinear, "stories": st.n}
        print(f"{case}: {full} instructions per sub-step = building {b} (of which the dense "
              f"Phi s {2 * n2 * n2}) + devices and coupling {nomeas - b} + measures "
              f"{full - nomeas}; transcendental and divisions {tf} = building {tb} + devices "
              f"{tn - tb} + measures {tf - tn}; fmin/fmax {mf}",
              file=sys.stderr if args.json else sys.stdout)
    if args.json:
        print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
