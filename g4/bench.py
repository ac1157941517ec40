"""Benchmark of g4 against its peers: ``python -m g4.bench [--quick]``.

Measured side by side in one run, printed as ratios (the machines are shared and noisy):

* batched slerp of 100 000 pose pairs at random t against pytransform3d's
  ``dual_quaternions_sclerp`` on the same pairs (target: at least 2× its throughput);
* the same slerp on the same poses built in other forms: by ``g4.rotation`` times
  ``g4.translation`` (products carrying ε¹ terms) and as a product with the identity, against
  pytransform3d and against the matrix-built elements (issue 15's targets: at least 3×
  pytransform3d on every form, within 1.2× of the leading form);
* applying one pose to 1 000 000 points against a numpy 4×4 matrix product on homogeneous
  points (target: within 3× of it; issue 15's: 2×).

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
    # The same poses in the other forms an element comes in: built by `rotation` and
    # `translation` (products carrying ε¹ terms), and as a product with the identity.
    rot, trans = _rotation_built(m0), _rotation_built(m1)
    forms = {
        "from_matrix": (s0, s1),
        "rotation * translation": (rot, trans),
        "product with identity": (s0 * g4.identity(), s1 * g4.identity()),
    }
    # Interleaved rounds, best of each: a noisy neighbour slows every form alike.
    best = dict.fromkeys(forms, np.inf)
    peer = np.inf
    for _ in range(repeats):
        for name, (a, b) in forms.items():
            start = time.perf_counter()
            g4.slerp(a, b, t)
            best[name] = min(best[name], time.perf_counter() - start)
        peer = min(peer, _best(lambda: ptr.dual_quaternions_sclerp(dq0, dq1, t), 1))
    print("slerp by the form of its inputs (same poses, same t; interleaved rounds):")
    for name, took in best.items():
        print(
            f"  {name:<26} {took * 1e3:9.2f} ms   {peer / took:5.2f}x pytransform3d   "
            f"{took / best['from_matrix']:5.2f}x from_matrix's"
        )
    print(f"apply one pose to {n_points:,} points")
    print(f"  Element.apply                     {apply_ours * 1e3:9.2f} ms")
    print(f"  numpy 4x4 @ homogeneous points    {apply_np * 1e3:9.2f} ms")
    print(f"  time ratio g4 / numpy             {apply_ours / apply_np:9.2f}x   (target <= 3x)")
    print(f"  max |point difference|            {apply_diff:9.2e}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m g4.bench", description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="10x smaller sizes, for a smoke run")
    return run(quick=parser.parse_args(argv).quick)


if __name__ == "__main__":
    raise SystemExit(main())
