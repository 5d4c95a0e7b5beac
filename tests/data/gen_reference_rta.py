"""Regenerate tests/data/reference_rta_1v1.jsonl: random cases filtered by the
reference filter, run-time-assurance 1.18.6 `Inspection1v1RTA`.

    python3 -m venv /tmp/rtavenv
    /tmp/rtavenv/bin/pip install run-time-assurance==1.18.6 safe-autonomy-simulation==2.2.0
    /tmp/rtavenv/bin/python tests/data/gen_reference_rta.py > tests/data/reference_rta_1v1.jsonl

Each line is a `halo rta filter` case plus the reference answer
(`reference.u_act`, `reference.intervening`, `reference.solver_failed`:
the reference passes the desired command when its QP fails, a defect halo
does not copy, so those cases are not compared). The reference computes in
float32 (jax), hence the test's tolerance. The test
`rta_filter_matches_the_reference_filter_case_by_case` feeds the cases to
`halo rta filter --set inspection-1v1 --no-guard` and compares line by line.
"""
import json
import math
import sys
import warnings

import numpy as np
from run_time_assurance.zoo.cwh.inspection_1v1 import Inspection1v1RTA

N_CASES = 400
rng = np.random.default_rng(20261216)
rta = Inspection1v1RTA()


def unit(v):
    return v / np.linalg.norm(v)


for k in range(N_CASES):
    # A spread of distances, biased toward the chief where barriers bind.
    r = rng.uniform(16.0, 400.0) if k % 2 else rng.uniform(16.0, 60.0)
    p = unit(rng.normal(size=3)) * r
    kind = k % 4
    if kind == 0:  # drifting slowly
        v = rng.normal(size=3) * 0.05
    elif kind == 1:  # closing on the chief
        v = -unit(p) * rng.uniform(0.05, 0.6) + rng.normal(size=3) * 0.02
    elif kind == 2:  # fast, near the speed / velocity limits
        v = unit(rng.normal(size=3)) * rng.uniform(0.2, 0.95)
    else:
        v = rng.normal(size=3) * 0.2
    theta = rng.uniform(0.0, 2.0 * math.pi)
    sun = [math.cos(theta), math.sin(theta), 0.0]
    u_des = rng.uniform(-1.0, 1.0, size=3)
    if k % 3 == 0:  # full thrust at the chief
        u_des = -unit(p) * 1.0
    state = np.array([*p, *v, theta, 0.0])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        u = np.asarray(rta.filter_control(state, 1.0, np.array(u_des)), dtype=float)
    # The reference passes the desired command when its QP fails (a known
    # defect halo does not copy): such cases are marked, not compared.
    failed = any("could not find a solution" in str(w.message) for w in caught)
    case = {
        "position": [float(x) for x in p],
        "velocity": [float(x) for x in v],
        "sun": sun,
        "u_des": [float(x) for x in u_des],
        "reference": {"u_act": [float(x) for x in u], "intervening": bool(rta.intervening), "solver_failed": failed},
    }
    sys.stdout.write(json.dumps(case) + "\n")
