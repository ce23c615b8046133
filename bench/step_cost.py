"""Where one engine sub-step's work goes: CasADi instruction counts by component.

For the two cases of ``bench/simulation.py`` (at its 20 ms step), the
instruction count of the sub-step Function (:func:`mfdopt.simulate.graph.substep_function`)
with the measure accumulators, without them, and of the bare building
(no devices: the exact linear update and the recorded accelerations). The
difference between the last two is the devices with their coupling (the
predictor and corrector products and the device steps). Counts, not times:
they do not depend on the machine's load.
"""

from __future__ import annotations

import argparse
import json
import sys

from mfdopt.simulate import graph
from simulation import make_case


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object last")
    args = ap.parse_args(argv)
    out = {}
    for case in ("short_elcentro", "tall_wind"):
        st, bare, *_ = make_case(case, True)
        full = graph.substep_function(st, 0.02, float("inf"), True)[0].n_instructions()
        nomeas = graph.substep_function(st, 0.02, float("inf"), False)[0].n_instructions()
        b = graph.substep_function(bare, 0.02, float("inf"), False)[0].n_instructions()
        n2 = 2 * st.n
        out[case] = {"substep": full, "measures": full - nomeas, "devices_and_coupling":
                     nomeas - b, "bare_building": b, "dense_state_update": 2 * n2 * n2,
                     "devices": st.n_nonlinear, "stories": st.n}
        print(f"{case}: {full} instructions per sub-step = building {b} (of which the dense "
              f"Phi s {2 * n2 * n2}) + devices and coupling {nomeas - b} + measures "
              f"{full - nomeas}", file=sys.stderr if args.json else sys.stdout)
    if args.json:
        print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
