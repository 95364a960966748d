"""drillctl: attitude control of directional drilling tools.

Implements the kinematic tool model, Panchal's PI and the quasi-bilinear PI (QBPI)
controller of Inyang & Whidborne, the low- and high-fidelity simulation models, the
stability analyses of the paper and a batch study tool over a Parquet run database.

Internal unit system (every number below the spec loader is in it):
time in minutes, angles in radians, lengths in feet; so curvature in rad/ft,
rate of penetration in ft/min, integral gains in 1/min.  Toolface-servo parameters
keep the paper's seconds (``ta_s``, ``kp_per_s`` ...).  Names carry their unit.
"""

__version__ = "0.1.0"
