"""The circular test of ISO 230-4, as a ballbar measures it: the tool tip's radius about a
fixed centre while the machine interpolates a circle, clockwise and counter-clockwise.

The ballbar sees only the distance from its pivot (the circle's centre) to the tool tip, so the
figures here are functions of the radial deviation ``dr(θ) = |tip - centre| - R`` of the
*simulated* tip in the test's plane, over the samples where the command runs on the circle at
the programmed feed (the feed-in and feed-out arcs, where the machine accelerates, are left
out: ISO 230-4 overruns the circle for the same reason). Per direction:

* **circular deviation** G: the radial band enclosing the path about the nominal centre,
  max dr - min dr (ISO 230-4 §3.4, about the measuring instrument's centre);
* **radius deviation**: the mean of dr (what a ballbar reports as the radius error);
* **best-fit ellipse**: the least-squares fit of dr = c0 + c1 cos θ + s1 sin θ + a cos 2θ +
  b sin 2θ. Its 2θ term is the ellipse a servo mismatch draws: peak-to-valley amplitude
  2 sqrt(a² + b²), major axis at ½ atan2(b, a). The 1θ terms are a centre offset;
* **reversal spikes**: at each quadrant crossing (θ = 0, 90, 180, 270°), where one axis
  reverses, the largest residual of the fit within ±`SPIKE_WINDOW_DEG`, against the median
  residual just outside it: friction or backlash shows here.

Angles are those of the plane's first axis towards its second (XY: from +X towards +Y).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from machine_sim.evaluate.results import RunResult

__all__ = ["PLANES", "SPIKE_WINDOW_DEG", "circular_test", "circular_test_of", "fit_ellipse"]

PLANES: Mapping[str, tuple[int, int]] = {"XY": (0, 1), "YZ": (1, 2), "ZX": (2, 0)}
"""Indices of the plane's first and second axes in the workpiece frame."""
SPIKE_WINDOW_DEG = 5.0
"""Half-width of the window about a quadrant crossing where a reversal spike is looked for."""
# The command counts as on the circle within this fraction of R (an arc's command lies on it to
# rounding; a straight move that touches the circle, such as a plunge along its tangent, leaves
# it within a few samples), and at the programmed feed within this fraction of it.
_ON_CIRCLE_RTOL = 1e-6
_AT_FEED_RTOL = 0.01
# The reference band for a spike: residuals between these angles (deg) from the crossing.
_SPIKE_BASE_DEG = (10.0, 20.0)


def fit_ellipse(theta: np.ndarray, dr: np.ndarray) -> tuple[dict[str, float], np.ndarray]:
    """Least-squares dr(θ) = c0 + c1 cos θ + s1 sin θ + a cos 2θ + b sin 2θ.

    Returns the mean term, the centre offset (amplitude of the 1θ term, mm), the ellipse's
    peak-to-valley amplitude 2 sqrt(a² + b²) (mm) and its major axis (deg, in [-90, 90)); and
    the residual of the fit per sample."""
    basis = np.stack(
        (np.ones_like(theta), np.cos(theta), np.sin(theta), np.cos(2 * theta), np.sin(2 * theta)),
        axis=-1,
    )
    coef, *_ = np.linalg.lstsq(basis, dr, rcond=None)
    c0, c1, s1, a, b = (float(c) for c in coef)
    axis_deg = float(np.degrees(0.5 * np.arctan2(b, a)))
    figures = {
        "mean_mm": c0,
        "centre_offset_mm": float(np.hypot(c1, s1)),
        "ellipse_amplitude_mm": 2.0 * float(np.hypot(a, b)),
        "ellipse_axis_deg": (axis_deg + 90.0) % 180.0 - 90.0,
    }
    return figures, dr - basis @ coef


def _spikes(theta: np.ndarray, residual: np.ndarray) -> dict[str, float]:
    """The reversal spike at each quadrant crossing: the largest |residual| within the window
    minus the median |residual| of the band beside it (0 where no samples fall there)."""
    out = {}
    for crossing in (0, 90, 180, 270):
        off = np.degrees(np.angle(np.exp(1j * (theta - np.radians(crossing)))))
        near = np.abs(off) <= SPIKE_WINDOW_DEG
        base = (np.abs(off) >= _SPIKE_BASE_DEG[0]) & (np.abs(off) <= _SPIKE_BASE_DEG[1])
        if not near.any() or not base.any():
            out[f"{crossing}"] = 0.0
            continue
        peak = float(np.max(np.abs(residual[near])))
        out[f"{crossing}"] = max(peak - float(np.median(np.abs(residual[base]))), 0.0)
    return out


def circular_test(
    tip_sim_mm: np.ndarray,
    tip_cmd_mm: np.ndarray,
    dt_s: float,
    *,
    centre_mm: np.ndarray,
    radius_mm: float,
    plane: str,
    feed_mm_min: float,
) -> dict[str, Any]:
    """The circular test's figures (module docstring) for each direction run.

    Parameters
    ----------
    tip_sim_mm, tip_cmd_mm : ndarray, shape (N, 3)
        Simulated and commanded tool tips in the workpiece frame, per servo cycle.
    dt_s : float
        The servo period.
    centre_mm, radius_mm, plane, feed_mm_min
        The nominal circle and the programmed feed.

    Returns
    -------
    dict
        ``{"ccw": {...}, "cw": {...}}`` (a direction the run does not take is absent), each
        with ``samples``, ``circular_deviation_mm``, ``radius_deviation_mm``,
        ``ellipse_amplitude_mm``, ``ellipse_axis_deg``, ``centre_offset_mm``,
        ``reversal_spikes_mm`` (per crossing, deg -> mm) and ``theta_rad``, ``dr_mm`` (the
        polar data, for the plot).
    """
    u, v = PLANES[plane]
    centre = np.asarray(centre_mm, dtype=float)
    rel_cmd = tip_cmd_mm[:, [u, v]] - centre[[u, v]]
    rel_sim = tip_sim_mm[:, [u, v]] - centre[[u, v]]
    off_plane = np.abs(tip_cmd_mm[:, 3 - u - v] - centre[3 - u - v])
    theta_cmd = np.unwrap(np.arctan2(rel_cmd[:, 1], rel_cmd[:, 0]))
    speed = np.gradient(theta_cmd, dt_s) * radius_mm  # signed tangential speed, mm/s
    feed = feed_mm_min / 60.0
    on = (np.abs(np.hypot(*rel_cmd.T) - radius_mm) <= _ON_CIRCLE_RTOL * radius_mm) & (
        off_plane <= _ON_CIRCLE_RTOL * radius_mm
    )
    out: dict[str, Any] = {}
    for name, sign in (("ccw", 1.0), ("cw", -1.0)):
        rows = on & (np.abs(sign * speed - feed) <= _AT_FEED_RTOL * feed)
        if np.count_nonzero(rows) < 16:
            continue
        theta = np.arctan2(rel_sim[rows, 1], rel_sim[rows, 0])
        dr = np.hypot(*rel_sim[rows].T) - radius_mm
        fit, residual = fit_ellipse(theta, dr)
        spikes = _spikes(theta, residual)
        out[name] = {
            "samples": int(np.count_nonzero(rows)),
            "covered_deg": float(np.degrees(np.ptp(np.unwrap(theta)))),
            "circular_deviation_mm": float(np.ptp(dr)),
            "radius_deviation_mm": float(np.mean(dr)),
            "ellipse_amplitude_mm": fit["ellipse_amplitude_mm"],
            "ellipse_axis_deg": fit["ellipse_axis_deg"],
            "centre_offset_mm": fit["centre_offset_mm"],
            "reversal_spikes_mm": spikes,
            "reversal_spike_max_mm": max(spikes.values()),
            "theta_rad": theta,
            "dr_mm": dr,
        }
    return out


def circular_test_of(result: RunResult, spec: Any) -> dict[str, Any]:
    """`circular_test` of a run, the circle given by a ``[circular_test]`` spec (plane,
    centre_mm, radius_mm, feed_mm_min)."""
    return circular_test(
        result.tool_sim.tip_mm,
        result.tool_cmd.tip_mm,
        result.dt_s,
        centre_mm=np.asarray(spec.centre_mm),
        radius_mm=spec.radius_mm,
        plane=spec.plane,
        feed_mm_min=spec.feed_mm_min,
    )
