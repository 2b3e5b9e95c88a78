"""``ffsms-drake mpc-design`` and ``ffsms-drake msd``: the Chapter 3 MPC."""

from __future__ import annotations

import json
import math

import numpy as np

from ffsms_drake.cli.main import UsageError
from ffsms_drake.control.gains import OMEGA_N, ZETA, pd_gains
from ffsms_drake.mpc.design import (
    augment,
    design_laguerre_mpc,
    dominant_lqr_pole,
    error_model,
)

# Sensible ranges of the design's arguments, (low, high, unit, low excluded): beyond them the
# Riccati equation or the Laguerre Gramian is ill-conditioned, or (N) the design takes minutes;
# each is refused up front, named.
LIMITS = {
    "--omega-n": (0.0, 1e3, " rad/s", True), "--zeta": (0.0, 100.0, "", True),
    "--kp": (0.0, 1e6, " 1/s^2", False), "--kd": (0.0, 1e4, " 1/s", False),
    "--Tp": (0.0, 1e3, " s", True), "--R": (1e-12, 1e12, "", False), "--p": (0.0, 1e3, " 1/s", True),
}
N_MAX = 100


def _finite(name: str, v: float, *, positive: bool = False) -> float:
    """``v`` if finite (and > 0 with ``positive``) and inside ``LIMITS[name]``, else UsageError."""
    if not math.isfinite(v) or (positive and v <= 0):
        kind = "a positive finite number" if positive else "a finite number"
        raise UsageError(f"{name} must be {kind}, got {v!r}")
    if name in LIMITS:
        lo, hi, unit, open_low = LIMITS[name]
        if not ((lo < v) if open_low else (lo <= v)) or v > hi:
            raise UsageError(f"{name} must be in {'(' if open_low else '['}{lo:g}, {hi:g}]{unit}, got {v!r}")
    return v


def _p_value(text: str):
    if text.strip().lower() == "auto":
        return None
    try:
        p = float(text)
    except ValueError:
        raise UsageError(f"--p must be 'auto' or a positive number, got {text!r}") from None
    return _finite("--p", p, positive=True)


def design_report(*, kp: float, kd: float, N: int, Tp: float, R: float, p=None) -> dict:
    """Design the per-axis MPC on the error model of Eq. (4-10), Eq. (4-11) and describe it.

    Args:
        kp (1/s^2), kd (1/s): PD gains of the error model.
        N: number of Laguerre functions. Tp: horizon (s). R: weight on u'.
        p: scaling factor (1/s), None for the dominant LQR pole.
    """
    A, B, C = augment(*error_model(kp, kd))  # Eq. (4-11)
    Q = C.T @ C
    p_lqr = dominant_lqr_pole(A, B, Q, R)
    d = design_laguerre_mpc(A, B, Q, R, p_lqr if p is None else p, N, Tp)
    poles = d.closed_loop_poles()
    return {
        "K_P": kp,
        "K_D": kd,
        "N": N,
        "Tp_s": Tp,
        "R": R,
        "p": d.p[0],
        "p_source": "dominant LQR pole" if p is None else "given",
        "dominant_lqr_pole": p_lqr,
        "K_mpc": d.K[0].tolist(),
        "closed_loop_poles": [[float(z.real), float(z.imag)] for z in poles],
    }


def _run_design(args) -> int:
    have_pd = args.kp is not None or args.kd is not None
    have_wn = args.omega_n is not None or args.zeta is not None
    if have_pd and have_wn:
        raise UsageError("give either --omega-n/--zeta or --kp/--kd, not both")
    if have_pd:
        if args.kp is None or args.kd is None:
            raise UsageError("--kp and --kd must be given together")
        kp, kd = _finite("--kp", args.kp), _finite("--kd", args.kd)
    else:
        omega_n = _finite("--omega-n", OMEGA_N if args.omega_n is None else args.omega_n,
                          positive=True)
        zeta = _finite("--zeta", ZETA if args.zeta is None else args.zeta, positive=True)
        kp, kd = pd_gains(omega_n, zeta)  # Eq. (4-29)
    if not 1 <= args.N <= N_MAX:
        raise UsageError(f"--N must be an integer in [1, {N_MAX}], got {args.N}")
    Tp = _finite("--Tp", args.Tp, positive=True)
    R = _finite("--R", args.R, positive=True)
    p = _p_value(args.p)
    try:
        r = design_report(kp=kp, kd=kd, N=args.N, Tp=Tp, R=R, p=p)
    except (RuntimeError, ArithmeticError, np.linalg.LinAlgError) as e:
        raise UsageError(f"the MPC design fails for these arguments ({str(e).splitlines()[0]}); "
                         "try a smaller --omega-n or --Tp, or an R nearer 1e-6") from None
    if args.json:
        print(json.dumps(r, indent=2))
        return 0
    print(f"error model (Eq. (4-10)): K_P = {r['K_P']:.6g} 1/s^2, K_D = {r['K_D']:.6g} 1/s")
    print(f"N = {r['N']}, Tp = {r['Tp_s']:g} s, R = {r['R']:g}, Q = C^T C")
    if p is None:
        print(f"p = {r['p']:.6g} 1/s (the dominant LQR pole)")
    else:
        print(f"p = {r['p']:.6g} 1/s (given; dominant LQR pole {r['dominant_lqr_pole']:.6g} 1/s)")
    print("K_mpc = [" + ", ".join(f"{k:.6g}" for k in r["K_mpc"]) + "]   (Eq. (3-31))")
    poles = ", ".join(
        f"{re:.4f}{im:+.4f}i" if im else f"{re:.4f}" for re, im in r["closed_loop_poles"]
    )
    print(f"poles of A - B K_mpc: {poles} 1/s")
    return 0


def _run_msd(args) -> int:
    from ffsms_drake.scenarios import msd

    cfg = msd.load_config(args.config) if args.config else msd.load_config()
    m = msd.run(args.out, force=args.force, config=cfg)
    u, c = m["unconstrained"], m["constrained"]
    print(f"p = {m['p']:.6g}, K_mpc = {np.round(m['K_mpc'], 2).tolist()}")
    print(f"unconstrained: x_max = {u['x_max_m']:.5f} m at {u['t_at_max_s']:.4f} s")
    print(f"constrained:   x_max = {c['x_max_m']:.5f} m at {c['t_at_max_s']:.4f} s "
          f"(limit {c['x_limit_m']} m), min force {c['u_min_N']:.2f} N at {c['t_at_u_min_s']:.4f} s")
    print(f"wrote {args.out}")
    return 0


def register(subparsers) -> None:
    """Add the ``mpc-design`` and ``msd`` sub-commands."""
    p = subparsers.add_parser(
        "mpc-design", help="Laguerre MPC gain of the per-axis error model (Sections 3.2, 4.2.2)"
    )
    p.add_argument("--omega-n", type=float, default=None,
                   help="natural frequency of the PD loop, rad/s (default 7.532)")
    p.add_argument("--zeta", type=float, default=None, help="damping ratio (default 0.7)")
    p.add_argument("--kp", type=float, default=None, help="K_P directly, 1/s^2")
    p.add_argument("--kd", type=float, default=None, help="K_D directly, 1/s")
    p.add_argument("--N", type=int, default=10, help="number of Laguerre functions (default 10)")
    p.add_argument("--Tp", type=float, default=6.0, help="prediction horizon, s (default 6)")
    p.add_argument("--R", type=float, default=1e-6, help="weight on u' (default 1e-6)")
    p.add_argument("--p", default="auto",
                   help="scaling factor, 1/s, or 'auto' for the dominant LQR pole (default)")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.set_defaults(func=_run_design)

    q = subparsers.add_parser("msd", help="mass-damper-spring example, Figures 3-4 and 3-5")
    q.add_argument("--out", required=True, help="result folder")
    q.add_argument("--force", action="store_true", help="replace an existing result folder")
    q.add_argument("--config", default=None, help="YAML scenario (default scenarios/msd.yaml)")
    q.set_defaults(func=_run_msd)
