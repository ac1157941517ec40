"""Benchmark: vectorised nearest-point search against ``scipy.optimize.minimize`` per point.

Both start from the same coarse-grid guesses (`BezierPatch.start_guesses`) on points scattered
within ±0.5 mm of the paper's bicubic patch (Table 5), and both minimise ½|r(u, v) − p|² on the
continued patch (the default ``clamp=False``). scipy runs BFGS with the exact gradient from the
same `BezierPatch.derivatives`, one point at a time, which is what a per-point loop costs.

Run as ``python -m machine_sim.bench.table_nearest [--n-points N] [--seed S]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize

from machine_sim.geometry.surfaces import PAPER_SURFACES, BezierPatch

__all__ = ["bench_nearest"]

# scipy's BFGS stops when |∇f|∞ falls below this (f in mm², |r_u|, |r_v| ~ 6 mm): parameters
# then agree with Newton's to ~1e-9, so both searches reach similar accuracy. Tighter only adds
# evaluations that end in BFGS's "precision loss" line-search stop, not accuracy.
_SCIPY_GTOL = 1e-8
# Agreement demanded of the two answers: parameters and distances (mm).
_AGREE_UV = 1e-6
_AGREE_MM = 1e-9
_TARGET_RATIO = 50.0  # issue 3's target speed-up


def _scipy_nearest(
    patch: BezierPatch, points: NDArray[np.float64], uv0: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Nearest parameters (N, 2) by one `scipy.optimize.minimize` call per point."""

    def objective(uv: NDArray[np.float64], p: NDArray[np.float64]):
        r, r_u, r_v = patch.derivatives(uv[0], uv[1])
        d = r - p
        return 0.5 * d @ d, np.array([r_u @ d, r_v @ d])

    out = np.empty_like(uv0)
    for k, (p, start) in enumerate(zip(points, uv0, strict=True)):
        out[k] = minimize(
            objective, start, args=(p,), jac=True, method="BFGS", options={"gtol": _SCIPY_GTOL}
        ).x
    return out


def bench_nearest(n_points: int = 10_000, seed: int = 0) -> dict:
    """Time `BezierPatch.nearest` against per-point scipy on points near the bicubic patch.

    Parameters
    ----------
    n_points : int
        How many points, drawn at uniform (u, v) in [0, 1]² and pushed off along the normal by
        a uniform distance in [−0.5, 0.5] mm.
    seed : int
        Seed of `numpy.random.default_rng`.

    Returns
    -------
    dict
        ``n_points``, ``ours_s`` (the whole vectorised search, grid start included),
        ``guesses_s`` (the grid start alone), ``scipy_s`` (the per-point loop, grid start not
        included), ``ratio`` = scipy_s / ours_s, ``target_ratio``, ``max_uv_diff``,
        ``max_distance_diff_mm`` and ``agree`` (both within their tolerances).
    """
    patch = PAPER_SURFACES["bicubic"]
    rng = np.random.default_rng(seed)
    uv_true = rng.uniform(0.0, 1.0, (n_points, 2))
    offset_mm = rng.uniform(-0.5, 0.5, n_points)
    points_mm = patch.position(*uv_true.T) + offset_mm[:, None] * patch.normal(*uv_true.T)

    patch.start_guesses(points_mm[:1])  # build the cached start grid outside the timings
    t0 = time.perf_counter()
    uv_ours, foot_ours = patch.nearest(points_mm)
    ours_s = time.perf_counter() - t0

    t0 = time.perf_counter()
    uv0 = patch.start_guesses(points_mm)
    guesses_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    uv_scipy = _scipy_nearest(patch, points_mm, uv0)
    scipy_s = time.perf_counter() - t0

    foot_scipy = patch.position(*uv_scipy.T)
    dist_ours = np.linalg.norm(points_mm - foot_ours, axis=1)
    dist_scipy = np.linalg.norm(points_mm - foot_scipy, axis=1)
    max_uv_diff = float(np.abs(uv_ours - uv_scipy).max())
    max_distance_diff = float(np.abs(dist_ours - dist_scipy).max())
    return {
        "n_points": n_points,
        "ours_s": ours_s,
        "guesses_s": guesses_s,
        "scipy_s": scipy_s,
        "ratio": scipy_s / ours_s,
        "target_ratio": _TARGET_RATIO,
        "max_uv_diff": max_uv_diff,
        "max_distance_diff_mm": max_distance_diff,
        "agree": max_uv_diff <= _AGREE_UV and max_distance_diff <= _AGREE_MM,
    }


def format_result(result: dict) -> str:
    """The benchmark's result as a few printable lines."""
    verdict = "meets" if result["ratio"] >= result["target_ratio"] else "MISSES"
    return "\n".join(
        [
            f"nearest point, bicubic patch, {result['n_points']} points near the surface",
            f"  ours (vectorised Newton)   {result['ours_s']:9.4f} s "
            f"(grid start {result['guesses_s']:.4f} s)",
            f"  scipy.optimize.minimize    {result['scipy_s']:9.4f} s (BFGS, per point)",
            f"  ratio                      {result['ratio']:9.1f}x "
            f"({verdict} the {result['target_ratio']:.0f}x target)",
            f"  agreement                  max |Δuv| = {result['max_uv_diff']:.2e}, "
            f"max |Δdistance| = {result['max_distance_diff_mm']:.2e} mm "
            f"({'agree' if result['agree'] else 'DISAGREE'})",
        ]
    )


def main(argv: list[str] | None = None) -> int:
    """Command line: run `bench_nearest` and print its result; exit 1 if the answers disagree."""
    parser = argparse.ArgumentParser(
        prog="python -m machine_sim.bench.table_nearest", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--n-points", type=int, default=10_000, help="points (default 10000)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    args = parser.parse_args(argv)
    result = bench_nearest(args.n_points, args.seed)
    print(format_result(result))
    return 0 if result["agree"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
