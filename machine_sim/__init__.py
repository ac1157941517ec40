"""machine_sim: surfaces → precision poses → CI or MI interpolation → a simulated 5-axis mill.

Uses `g4` for the algebra; `g4` never uses `machine_sim`.
"""

__version__ = "0.1.0"
