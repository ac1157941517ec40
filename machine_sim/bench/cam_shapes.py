"""Programs in the shapes CAM posts write, written for machine-sim (not copied from any post's
output): the samples `tests/test_cam_posts.py` checks against values worked by hand and
`machine_sim.bench.input_fuzz` mutates, kept here once for both.

Each is the shape of one post's output (header, tool change, a 5-axis body under TCP in G94
and G93, arcs, dwell, stops, ending): a LinuxCNC post as Fusion 360 writes it, a Fanuc-style
Mastercam / hyperMILL / PowerMill post, and APT CL data as Siemens NX's CLSF and CATIA write
it. Each runs on ``trunnion_ac`` in mode tcp as the scenario `scenario_toml` writes for it,
the Fanuc shape with `FANUC_KEYS` (its words are axis values with TCP off).
"""

from __future__ import annotations

__all__ = ["CATIA_APT", "FANUC_KEYS", "FANUC_STYLE", "FUSION", "NX_CLSF", "scenario_toml"]

# Fusion 360's LinuxCNC post, in shape: a 5-axis TCP body (M428) after a TCP-off retract.
FUSION = """\
%
O1001
(FUSION-STYLE LINUXCNC OUTPUT, WRITTEN FOR MACHINE-SIM)
(T1  D=6. CR=0. - FLAT END MILL)
G90 G94 G17 G91.1
G21
G17 G21 G40 G49 G80 G90
T1 M6
S8000 M3
M8
G54
G53 G0 Z-300.
M428
G0 X-20. Y0. A0. C0.
G43 Z15. H1
G64 P0.01
G0 Z5.
G1 Z0. F300.
G1 X0. F1200.
G3 X10. Y10. I0. J10.
G4 P0.5
G1 X20.
G1 X20. Y20. A10. C30.
M0
G93
G1 X10. Y20. A10. C60. F30.
G94
G1 X0. F1200.
G0 Z15.
M429
M9
M5
G28 G91 Z0.
G90
M30
%
"""


# Mastercam / hyperMILL / PowerMill (a generic Fanuc-style LinuxCNC post), in shape.
FANUC_STYLE = (
    "%\r\nO0100(FANUC-STYLE POST, WRITTEN FOR MACHINE-SIM)\r\n"
    "N10G00G17G21G40G49G80G90\r\n"
    "N20T1M06 ; tool 1\r\n"
    "N30G00G90G54X-20.Y0.A0.C0.S9000M03\r\n"
    "N40G43H1Z15.M08\r\n"
    "N50G99\r\n"
    "N60G01Z0.F300.\r\n"
    "N70X0.F1200.\r\n"
    "N80G90.1G03X10.Y10.I0.J10.\r\n"  # absolute centre (0, 10): the same arc as FUSION's
    "N90G91.1\r\n"
    "N100G01X+20.Y+1 0.A.0C0\r\n"  # a leading +, a space inside a number, .0
    "N110M01\r\n"
    "N120G04P0.25\r\n"
    "N130G00Z15.\r\n"
    "N140M05M09\r\n"
    "N150M30\r\n"
    "%\r\n(the listing after the end is never read)\r\nG81 X1 Y1 Z-3 R1"
)


# NX's CLSF in shape. MSYS: the points below are given in a frame whose origin is (10, -20, 5)
# in the part frame and whose X axis is the part's +Y, Y axis the part's -X (a quarter turn
# about Z): p_part = (10, -20, 5) + (-y', x', z').
NX_CLSF = """\
TOOL PATH/VARIABLE_CONTOUR,TOOL,BALL_MILL_D6
TLDATA/MILL,6.0000,3.0000,75.0000,0.0000,0.0000
MSYS/10.0000,-20.0000,5.0000,0.0000000,1.0000000,0.0000000,-1.0000000,0.0000000,0.0000000
$$ centerline data
PAINT/PATH
PAINT/SPEED,10
LOAD/TOOL,1
SELCTL/1
SPINDL/RPM,9000,CLW
AUTOPS
PAINT/COLOR,186
RAPID
GOTO/20.0000,0.0000,15.0000,0.0000000,0.0000000,1.0000000
PAINT/COLOR,211
FEDRAT/MMPM,600.0000
GOTO/20.0000,0.0000,0.0000
FEDRAT/MMPM,1200.0000
CIRCLE/20.0000,10.0000,0.0000,0.0000000,0.0000000,1.0000000,10.0000,0.0600,20.0000,0.0000
GOTO/30.0000,10.0000,0.0000
DELAY/0.3
GOTO/30.0000,20.0000,0.0000,0.0000000,0.1736482,0.9848078
OPSKIP/ON
CUTCOM/OFF
GOTO/20.0000,20.0000,0.0000,0.0000000,0.1736482,0.9848078
RAPID
GOTO/20.0000,20.0000,15.0000,0.0000000,0.0000000,1.0000000
PAINT/SPEED,10
PAINT/TOOL,NOMORE
END-OF-PATH
"""


# CATIA's APT output in shape: $$* comments, MULTAX, TLAXIS, INDIRV and 6-value GOTOs.
CATIA_APT = """\
$$* CATIA0
$$* Manufacturing1.1 (WRITTEN FOR MACHINE-SIM IN THE SHAPE OF CATIA APT)
PARTNO PART1
$$ OPERATION NAME : Multi-Axis Sweeping.1
$$ Start generation of : Multi-Axis Sweeping.1
UNITS/MM
MULTAX/ON
CUTTER/ 6.000000,  3.000000,  0.000000,  3.000000,  0.000000,  0.000000, 50.000000
TPRINT/T1 BALL MILL D 6,TOOL,1
LOADTL/1
SPINDL/  9000.0000,RPM,CLW
COOLNT/ON
TLAXIS/  0.000000,  0.000000,  1.000000
GOTO  /  -10.00000,  -20.00000,  15.00000
FEDRAT/   600.0000,MMPM
GOTO  /  -10.00000,  -20.00000,   0.00000,  0.000000,  0.000000,  1.000000
FEDRAT/  1200.0000,MMPM
INDIRV/  1.000000,  0.000000,  0.000000
CIRCLE/   0.00000, -20.00000,   0.00000,  0.000000,  0.000000, -1.000000, $
   10.00000
GOTO  /    0.00000, -10.00000,   0.00000,  0.000000,  0.000000,  1.000000
OPSTOP
GOTO  /   10.00000, -10.00000,   0.00000,  0.173648,  0.000000,  0.984808
$$ End of generation of : Multi-Axis Sweeping.1
FINI
"""


# TCP off: the Fanuc shape's words are axis values, and trunnion_ac's Z travels below 0: its
# G54 at Z -300.
FANUC_KEYS = "work_offsets_mm = { G54 = [0.0, 0.0, -300.0] }\n"


def scenario_toml(program: str, program_keys: str = "") -> str:
    """The scenario that runs ``program`` (a file name beside it) as these samples run: mode
    tcp, tool 1 of length 0 in the tool table, and ``program_keys`` (TOML lines of
    ``[program]``, such as `FANUC_KEYS`)."""
    return (
        f'name = "cam_post"\n[program]\npath = "{program}"\nmode = "tcp"\n'
        'tool_table_mm = { "1" = 0.0 }\n' + program_keys
    )
