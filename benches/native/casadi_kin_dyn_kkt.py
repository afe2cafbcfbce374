"""casadi_kin_dyn's constrained forward dynamics as generated C, for benches/bench_constrained.py
``--casadi-kin-dyn PYTHON``: run with the Python of a virtual environment that has
``cmeel-casadi-kin-dyn`` (its own Pinocchio and CasADi 3.6: keep it apart, and put its
``cmeel.prefix/lib/python3.X/site-packages`` first on PYTHONPATH).

    PYTHON casadi_kin_dyn_kkt.py ROBOT.urdf OUT_DIR PREFIX FOOT [FOOT ...]

writes OUT_DIR/PREFIX.c and .h with ``PREFIX_fdc(q, qd, tau) -> [q''; lambda]`` for the robot on a
free-flyer with a point contact (3 reactions, world axes) at each FOOT frame: Pinocchio's
algorithms on SX (``crba``, both halves; ``rnea`` at q'' = 0; each foot's frame Jacobian and
classical acceleration at q'' = 0, LOCAL_WORLD_ALIGNED) and ``casadi.solve`` of
[[H, -J^T], [J, 0]] [q''; lambda] = [tau - nle; -Jdot qd], generated with ``cse``; prints its
instruction counts as JSON."""

from __future__ import annotations

import json
import os
import sys

from casadi_kin_dyn import CasadiKinDyn  # first: it loads the libcasadi that its casadi needs

import casadi as ca  # noqa: E402

from casadi_counts import instruction_counts  # noqa: E402


def main() -> int:
    urdf, out, prefix, feet = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4:]
    with open(urdf, encoding="utf-8") as f:
        kd = CasadiKinDyn(f.read(), root_joint=CasadiKinDyn.JointType.FREE_FLYER)
    nq, nv = kd.nq(), kd.nv()
    q, qd, tau = ca.SX.sym("q", nq), ca.SX.sym("qd", nv), ca.SX.sym("tau", nv)
    B = kd.crba()(q)
    H = ca.triu(B) + ca.triu(B, False).T  # older Pinocchio fills the upper triangle only
    nle = kd.rnea()(q, qd, ca.SX.zeros(nv))
    lwa = CasadiKinDyn.LOCAL_WORLD_ALIGNED
    rows, bias = [], []
    for foot in feet:
        rows.append(kd.jacobian(foot, lwa)(q)[:3, :])
        v, w = kd.frameVelocity(foot, lwa)(q, qd)
        a, _ = kd.frameAcceleration(foot, lwa)(q, qd, ca.SX.zeros(nv))
        bias.append(a + ca.cross(w, v))  # classical acceleration of the foot's point at q'' = 0
    J, b = ca.vertcat(*rows), ca.vertcat(*bias)
    r = J.shape[0]
    x = ca.solve(ca.blockcat([[H, -J.T], [J, ca.SX(r, r)]]), ca.vertcat(tau - nle, -b))
    fn = ca.Function(f"{prefix}_fdc", [q, qd, tau], [ca.densify(x)], ["q", "qd", "tau"], ["out"], {"cse": True})
    gen = ca.CodeGenerator(f"{prefix}.c", {"with_header": True, "casadi_real": "double"})
    gen.add(fn)
    gen.generate(out + os.sep)
    counts = instruction_counts(fn, roots=True)
    print(json.dumps({"function": f"{prefix}_fdc", "counts": counts, "instructions": fn.n_instructions(),
                      "casadi": ca.__version__}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
