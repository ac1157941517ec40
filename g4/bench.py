"""Benchmark of g4 against its peers: ``python -m g4.bench [--quick]``.

Measured side by side in one run, printed as ratios (the machines are shared and noisy):

* batched slerp of 100 000 pose pairs at random t against pytransform3d's
  ``dual_quaternions_sclerp`` on the same pairs (target: at least 2× its throughput);
* the same slerp on the same poses built in other forms: by ``g4.rotation`` times
  ``g4.translation`` (products carrying ε¹ terms) and as a product with the identity, against
  pytransform3d and against the matrix-built elements (issue 15's targets: at least 3×
  pytransform3d on every form, within 1.2× of the leading form);
* applying one pose to 1 000 000 points against a numpy 4×4 matrix product on homogeneous
  points (target: within 3× of it; issue 15's: 2×);
* slerp, de Casteljau, power, log and apply (one pose per point) on every input form, first
  on a new element and again on the same one.

Each timing is the best of several repeats, which is the least noisy estimate of the cost.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np

import g4


def _best(fn: Callable[[], object], repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _random_matrices(rng: np.random.Generator, n: int) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    m = np.zeros((n, 4, 4))
    m[:, 0, :3] = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], 1)
    m[:, 1, :3] = np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], 1)
    m[:, 2, :3] = np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], 1)
    m[:, :3, 3] = rng.uniform(-100, 100, size=(n, 3))
    m[:, 3, 3] = 1.0
    return m


def _rotation_built(m: np.ndarray) -> g4.Element:
    """The poses of matrices ``m`` built as g4.rotation (about the origin, by the matrix's
    screw-free axis-angle) times g4.translation: elements that are products, not leading."""
    r = m[:, :3, :3]
    angle = np.arccos(np.clip((np.trace(r, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0))
    axis = np.stack((r[:, 2, 1] - r[:, 1, 2], r[:, 0, 2] - r[:, 2, 0], r[:, 1, 0] - r[:, 0, 1]), 1)
    axis = axis / np.linalg.norm(axis, axis=1, keepdims=True)
    t = m[:, :3, 3]
    distance = np.linalg.norm(t, axis=1)
    rotation = g4.rotation(angle, np.zeros_like(t), axis)
    return rotation * g4.translation(distance, t / distance[:, None])


def _operations(t: np.ndarray, pts: np.ndarray) -> dict[str, Callable[..., object]]:
    """The operations timed on every input form, each on two elements of the same poses."""
    return {
        "slerp": lambda a, b: g4.slerp(a, b, t),
        "de_casteljau": lambda a, b: g4.de_casteljau([a, b, a], t),
        "power": lambda a, b: a.power(t),
        "log": lambda a, b: a.log(),
        "apply": lambda a, b: a.apply(pts),
    }


def _print_forms(
    m0: np.ndarray,
    m1: np.ndarray,
    t: np.ndarray,
    pts: np.ndarray,
    repeats: int,
    peer_slerp: Callable[[], object],
) -> None:
    """Each operation on the same poses in the forms an element comes in: as `from_matrix`
    builds it (the leading form); built by `rotation` and `translation` (products carrying ε¹
    terms); as a product with the identity; and the rotation-built coefficients wrapped anew
    by ``g4.Element(coeffs)``, as user data arrives. The constructors and the product keep the
    leading (q, p) of a rigid transform with the element (immutable); ``g4.Element(coeffs)``
    finds it in the pass that checks the coefficients are finite. So each operation is timed
    once ("first": for the raw form on elements wrapped anew each round) and again on the same
    elements ("again"); and the construction from raw coefficients against
    the work it did before it kept anything (the finiteness check and the copy). Rounds are
    interleaved, best of each: a noisy neighbour slows all alike."""
    rot = (_rotation_built(m0), _rotation_built(m1))
    built = {
        "from_matrix": (g4.from_matrix(m0), g4.from_matrix(m1)),
        "rotation * translation": rot,
        "product with identity": (
            g4.from_matrix(m0) * g4.identity(),
            g4.from_matrix(m1) * g4.identity(),
        ),
    }
    raw = "from raw coefficients"

    def pair(form: str) -> tuple[g4.Element, g4.Element]:
        if form == raw:
            return g4.Element(rot[0].coeffs), g4.Element(rot[1].coeffs)
        return built[form]

    forms = [*built, raw]
    ops = _operations(t, pts)
    first = {(f, o): np.inf for f in forms for o in ops}
    again = dict(first)
    peer = np.inf
    for _ in range(repeats):
        for form in forms:
            # New elements each round (for the raw form: wrapped anew from the coefficients);
            # a new pair for every operation would time the allocator's churn of 77 MB of
            # coefficients more than the operation.
            a, b = pair(form)
            for name, op in ops.items():
                start = time.perf_counter()
                op(a, b)
                first[form, name] = min(first[form, name], time.perf_counter() - start)
                start = time.perf_counter()
                op(a, b)
                again[form, name] = min(again[form, name], time.perf_counter() - start)
        peer = min(peer, _best(peer_slerp, 1))
    print(
        f"by the form of the inputs ({len(t):,} poses; ms; x = time / from_matrix's; "
        "targets: within 1.2x, slerp >= 3x pytransform3d):"
    )
    print(f"  {'operation':<13}{'form':<24}{'first':>9}{'x':>7}{'again':>9}{'x':>7}")
    for name in ops:
        ref = again["from_matrix", name]
        for form in forms:
            f, g = first[form, name], again[form, name]
            print(f"  {name:<13}{form:<24}{f * 1e3:9.2f}{f / ref:7.2f}{g * 1e3:9.2f}{g / ref:7.2f}")
    coeffs = rot[0].coeffs
    build, check = np.inf, np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        g4.Element(coeffs)
        build = min(build, time.perf_counter() - start)
        start = time.perf_counter()
        if np.all(np.isfinite(coeffs)):
            coeffs.copy()
        check = min(check, time.perf_counter() - start)
    print(
        f"  g4.Element(coeffs) of {len(t):,} poses {build * 1e3:.2f} ms, against "
        f"{check * 1e3:.2f} ms for its finiteness check and copy alone ({build / check:.2f}x)"
    )
    for form in forms:
        f, g = first[form, "slerp"], again[form, "slerp"]
        print(
            f"  slerp, {form}: {peer / f:.2f}x pytransform3d's throughput on the first call, "
            f"{peer / g:.2f}x again"
        )


def run(quick: bool = False) -> int:
    from pytransform3d import trajectories as ptr  # noqa: PLC0415 (a [bench] extra)

    rng = np.random.default_rng(0)
    n_pairs = 10_000 if quick else 100_000
    n_points = 100_000 if quick else 1_000_000
    repeats = 3 if quick else 7

    m0, m1 = _random_matrices(rng, n_pairs), _random_matrices(rng, n_pairs)
    t = rng.uniform(size=n_pairs)
    s0, s1 = g4.from_matrix(m0), g4.from_matrix(m1)
    dq0 = ptr.dual_quaternions_from_transforms(m0)
    dq1 = ptr.dual_quaternions_from_transforms(m1)
    ours = _best(lambda: g4.slerp(s0, s1, t), repeats)
    theirs = _best(lambda: ptr.dual_quaternions_sclerp(dq0, dq1, t), repeats)
    # Same motions? Compare transformed points (S and −S are the same pose).
    pts = rng.normal(size=(n_pairs, 3))
    mt = ptr.transforms_from_dual_quaternions(ptr.dual_quaternions_sclerp(dq0, dq1, t))
    ref = np.einsum("nij,nj->ni", mt[:, :3, :3], pts) + mt[:, :3, 3]
    diff = np.abs(g4.slerp(s0, s1, t).apply(pts) - ref).max()

    pose = g4.from_matrix(m0[0])
    points = rng.uniform(-100, 100, size=(n_points, 3))
    homogeneous = np.concatenate((points, np.ones((n_points, 1))), axis=1)
    matrix = m0[0]
    apply_ours = _best(lambda: pose.apply(points), repeats)
    apply_np = _best(lambda: homogeneous @ matrix.T, repeats)
    apply_diff = np.abs(pose.apply(points) - (homogeneous @ matrix.T)[:, :3]).max()

    print(f"g4 benchmark ({'quick' if quick else 'full'} sizes; best of {repeats})")
    print(f"slerp of {n_pairs:,} pose pairs at random t")
    print(f"  g4.slerp                          {ours * 1e3:9.2f} ms")
    print(f"  pytransform3d sclerp              {theirs * 1e3:9.2f} ms")
    print(f"  throughput ratio g4 / peer        {theirs / ours:9.2f}x   (target >= 2x)")
    print(f"  max |point difference|            {diff:9.2e}")
    _print_forms(m0, m1, t, pts, repeats, lambda: ptr.dual_quaternions_sclerp(dq0, dq1, t))
    print(f"apply one pose to {n_points:,} points")
    print(f"  Element.apply                     {apply_ours * 1e3:9.2f} ms")
    print(f"  numpy 4x4 @ homogeneous points    {apply_np * 1e3:9.2f} ms")
    print(
        f"  time ratio g4 / numpy             {apply_ours / apply_np:9.2f}x   "
        "(target <= 3x; issue 15: 2x)"
    )
    print(f"  max |point difference|            {apply_diff:9.2e}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m g4.bench", description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="10x smaller sizes, for a smoke run")
    return run(quick=parser.parse_args(argv).quick)


if __name__ == "__main__":
    raise SystemExit(main())
