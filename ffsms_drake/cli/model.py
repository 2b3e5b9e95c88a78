"""``ffsms-drake model``: the Chapter 2 quantities at one configuration."""

from __future__ import annotations

import json
import math

import numpy as np

from ffsms_drake.model.barycentric import abcd
from ffsms_drake.model.dynamics import mass_matrix
from ffsms_drake.model.kinematics import (
    det_generalized_jacobian,
    end_effector_pose,
    generalized_jacobian,
    momentum_terms,
)
from ffsms_drake.model.parameters import FFSMSParameters, load_parameters
from ffsms_drake.model.workspace import barycenter_radius, workspace


def model_report(params: FFSMSParameters, q_deg, theta0_deg: float = 0.0) -> dict:
    """The quantities printed by ``ffsms-drake model`` (angles in degrees at this edge)."""
    q = np.radians(np.asarray(q_deg, dtype=float))
    th0 = math.radians(theta0_deg)
    pose = end_effector_pose(params, q, th0)
    D, Dq = momentum_terms(params, q)
    ws = workspace(params)
    R = float(barycenter_radius(params, q[0], q[1]))
    return {
        "q_deg": [float(x) for x in q_deg],
        "theta0_deg": float(theta0_deg),
        "abcd_m": list(abcd(params)),
        "pose": {"x_E_m": float(pose[0]), "y_E_m": float(pose[1]), "theta_E_deg": math.degrees(pose[2])},
        "H": mass_matrix(params, q).tolist(),
        "J_star": generalized_jacobian(params, q).tolist(),
        "det_J_star": float(det_generalized_jacobian(params, q)),
        "D0": float(D),
        "D0q": Dq.tolist(),
        "barycenter_radius_m": R,
        "pdw_annuli_m": [list(a) for a in ws.pdw],
        "in_pdw": bool(ws.in_pdw(R)),
    }


def _fmt_matrix(name, M):
    rows = [" ".join(f"{x:12.6f}" for x in row) for row in M]
    pad = " " * (len(name) + 3)
    return f"{name} = [" + ("\n" + pad).join(rows) + "]"


def _print_text(r):
    p = r["pose"]
    print(f"q = {r['q_deg']} deg, theta0 = {r['theta0_deg']} deg")
    print(f"a, b, c, d = {', '.join(f'{x:.6f}' for x in r['abcd_m'])} m   (Eq. (2-10))")
    print(f"pose: x_E = {p['x_E_m']:.6f} m, y_E = {p['y_E_m']:.6f} m, theta_E = {p['theta_E_deg']:.6f} deg   (Eq. (2-9))")
    print(_fmt_matrix("H", r["H"]) + "   (Eq. (2-57), kg m^2)")
    print(_fmt_matrix("J*", r["J_star"]) + "   (Eq. (2-37))")
    print(f"det J* = {r['det_J_star']:.9g} m^2   (Eq. (2-38))")
    print(f"0D = {r['D0']:.6f} kg m^2, 0Dq = [{', '.join(f'{x:.6f}' for x in r['D0q'])}] kg m^2   (Eq. (2-29))")
    ann = ", ".join(f"[{lo:.4f}, {hi:.4f}]" for lo, hi in r["pdw_annuli_m"])
    where = "PDW (a dynamic singularity may occur, depending on the path)" if r["in_pdw"] else "PIW"
    print(f"link-3 barycenter at R = {r['barycenter_radius_m']:.6f} m; PDW annuli {ann} m -> {where}")


def run(args) -> int:
    params = load_parameters(args.params) if args.params else FFSMSParameters.nominal()
    q = args.q
    if not all(math.isfinite(x) for x in q + [args.theta0]):
        raise ValueError("--q and --theta0 must be finite numbers (degrees)")
    r = model_report(params, q, args.theta0)
    if args.json:
        print(json.dumps(r, indent=2))
    else:
        _print_text(r)
    return 0


def register(subparsers) -> None:
    """Add the ``model`` sub-command."""
    p = subparsers.add_parser("model", help="kinematics, dynamics and workspace at one configuration")
    p.add_argument("--q", type=float, nargs=3, required=True, metavar=("Q1", "Q2", "Q3"),
                   help="joint angles, deg")
    p.add_argument("--theta0", type=float, default=0.0, help="base attitude, deg (default 0)")
    p.add_argument("--params", default=None, help="YAML file of FFSMSParameters (default: Table 5-1)")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.set_defaults(func=run)
