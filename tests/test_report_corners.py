"""The summary's line on a program's corners: blended, their deviations, kept and why."""

from __future__ import annotations

from machine_sim.evaluate.report import _corner_blend_line


def test_the_corner_line_says_what_blended_and_what_kept_its_stop() -> None:
    blends = {
        "corners": 12,
        "tip_deviation_max_mm": 0.0099,
        "axis_deviation_max_deg": 0.25,
        "half_width_min": 0.125,
        "kept": {"rapid": 3, "exact stop": 2},
    }
    assert _corner_blend_line(blends) == (
        "blended corners: 12, the largest tip deviation used 0.0099 mm, tool axis 0.250 deg, "
        "the narrowest blend 0.125 of a piece each side; kept as exact stops: 5 (rapid 3, "
        "exact stop 2)"
    )
    # A program whose every corner kept its stop: no deviations to report (was a KeyError).
    assert _corner_blend_line({"corners": 0, "kept": {"rapid": 4}}) == (
        "blended corners: 0; kept as exact stops: 4 (rapid 4)"
    )
    # Mode mi's blends: no reasons.
    mi = {k: v for k, v in blends.items() if k != "kept"}
    assert _corner_blend_line(mi).endswith("0.125 of a piece each side")


def test_the_corner_line_counts_the_blends_wider_than_half_a_move() -> None:
    blends = {
        "corners": 264,
        "tip_deviation_max_mm": 0.0014,
        "axis_deviation_max_deg": 0.078,
        "half_width_min": 0.102,
        "half_width_max": 1.5,
        "wider_than_half_a_move": 253,
        "kept": {"rapid": 6, "uneven moves": 2},
    }
    assert _corner_blend_line(blends) == (
        "blended corners: 264, the largest tip deviation used 0.0014 mm, tool axis 0.078 deg, "
        "the narrowest blend 0.102 of a piece each side, 253 wider than half a move (up to "
        "1.50); kept as exact stops: 8 (rapid 6, uneven moves 2)"
    )
