"""The project's own programs in scenarios/programs: what they show, and that they run on the
AC trunnion in every mode."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from machine_sim.machine.kinematics import check_travel, inverse_kinematics_path
from machine_sim.machine.model import load_machine
from machine_sim.programs import program_path, program_poses, programmed_time, read_program

PROGRAMS = Path(__file__).resolve().parents[1] / "scenarios" / "programs"
NGC = PROGRAMS / "five_axis_demo.ngc"
CL = PROGRAMS / "five_axis_demo.cl"
MODES = [("axis", 2), ("tcp", 2), ("vector", 2), ("mi", 2), ("mi", 3), ("mi", 5)]


@pytest.fixture(scope="module")
def machine():
    return load_machine()


@pytest.fixture(scope="module")
def ngc(machine):
    return program_poses(read_program(NGC, machine=machine), machine)


@pytest.fixture(scope="module")
def cl(machine):
    return program_poses(read_program(CL), machine)


def test_the_hand_written_program_shows_what_it_promises(ngc) -> None:
    prog = ngc.program
    text = NGC.read_text(encoding="utf-8")
    assert "M428" in text and "M429" in text
    assert prog.inverse_time.any() and (~prog.inverse_time & (prog.kind != "rapid")).any()
    assert prog.is_arc.sum() == 1
    c_deg = np.degrees(ngc.q[:, 4])
    assert c_deg.max() - c_deg.min() > 360.0  # C past one full turn
    tcp_cut = np.r_[False, prog.tcp[1:] & (prog.kind == "feed")]
    a_deg = np.degrees(ngc.q[:, 3])
    near_pole = tcp_cut & (np.abs(a_deg) < 1.0)
    assert near_pole.sum() >= 2 and np.ptp(np.sign(a_deg[near_pole])) == 2  # through A = 0
    assert {"M3", "M6", "S", "T"} <= set(prog.no_effect)
    assert "G64" not in prog.no_effect  # its P0.01 blends the corners
    # The chamfer in G93 at 1200 mm/min, one move at half the speed.
    feed = programmed_time(ngc).feed_mm_min[prog.inverse_time]
    np.testing.assert_allclose(np.sort(feed)[1:], 1200.0, rtol=1e-4)
    np.testing.assert_allclose(np.sort(feed)[0], 600.0, rtol=1e-4)


def test_the_cl_file_holds_the_same_cutting_moves(ngc, cl) -> None:
    cut = ngc.program.tcp & np.r_[True, ngc.program.kind != "rapid"]
    ngc_tips = ngc.tip_mm[np.flatnonzero(cut)[1:]]  # from the first cut on
    for tip in ngc_tips:
        assert np.min(np.linalg.norm(cl.tip_mm - tip, axis=1)) < 1e-3, tip
    assert np.degrees(np.ptp(cl.q[:, 4])) > 360.0


@pytest.mark.parametrize("name", ["ngc", "cl"])
@pytest.mark.parametrize(("mode", "order"), MODES)
def test_the_programs_run_within_travel_in_every_mode(request, machine, name, mode, order) -> None:
    poses = request.getfixturevalue(name)
    sigma = np.linspace(0.0, poses.n_moves, 32 * poses.n_moves + 1)
    tip, axis, q = program_path(poses, mode, order=order).evaluate_line(0, sigma)
    if q is None:
        q = inverse_kinematics_path(machine, tip, axis, path_parameter=sigma)
    check_travel(machine, q)
    # No C jump: at most a quarter turn between samples 1/32 of a move apart (C swings fast
    # only where the tool axis passes close to the pole, by the pole rule).
    assert np.max(np.abs(np.diff(q[:, 4]))) < np.pi / 4
