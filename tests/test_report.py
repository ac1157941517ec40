"""Tests of machine_sim.evaluate.report: the summary's feed lines and the pole hint."""

from __future__ import annotations

from machine_sim.evaluate.report import format_summary

STAT = {"max_neg": 0.0, "max_pos": 0.001, "range": 0.001, "rms": 0.0005, "max_abs": 0.001}


def _report(pole_hint: bool) -> dict:
    return {
        "scenario": "s",
        "method": "linear MI",
        "n": 4,
        "feed_mm_min": 2000.0,
        "passes": 5,
        "samples": 1000,
        "errors": {k: STAT for k in ("e_interp_mm", "e_jerk_mm", "e_servo_mm", "e_total_mm")}
        | {"e_orient_deg": STAT, "e_pole_deg": STAT, "lag_mm": STAT},
        "cycle_time_s": 30.0,
        "cutting_time_s": 28.0,
        "cutting_time_unscheduled_s": 6.0,
        "feed": {
            "cutting_time_lower_bound_s": 5.5,
            "command_limit_ratio_max": 0.98,
            "stops": 25,
            "planner": "optimal",
            "pole_hint": pole_hint,
            "pole_time_s": 20.0,
        },
        "expectations": [],
    }


def test_the_summary_prints_the_lower_bound_and_the_commands_limit_ratio() -> None:
    text = format_summary(_report(False))
    assert "lower bound 5.500 s" in text
    assert "largest ratio to a limit 0.9800 (25 stops, optimal planner)" in text
    assert "pole" not in text.split("tracking lag")[1]


def test_the_pole_hint_names_the_three_remedies() -> None:
    lines = format_summary(_report(True)).splitlines()
    hint = [ln for ln in lines if ln.startswith("the pole costs")]
    assert len(hint) == 1
    for key in ("lead_deg", "part_rotation_deg", "pole_tolerance_deg"):
        assert key in hint[0]
