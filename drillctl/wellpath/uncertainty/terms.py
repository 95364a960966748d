"""The term tables of the ISCWSA MWD error models, as data.

Each :class:`Term` is one error source: its ISCWSA code, its weighting function (an id of
:mod:`drillctl.kernels.survey_weights`), its 1-sigma magnitude in SI units and how it
propagates (random: independent at every station; systematic: one value for the whole
well; global: one value for every well, which within one well propagates as systematic).
Magnitudes are stored in SI (m, rad, m/s^2, nT, 1/m, or dimensionless); the tables below
give them in the units of the source documents and convert.

Sources
-------
``ISCWSA MWD Rev4``
    Williamson, H. S., "Accuracy Prediction for Directional Measurement While Drilling",
    SPE 67616, SPE Drilling & Completion 15(4), 2000 (the terms, weighting functions and
    propagation); magnitudes of ISCWSA MWD revision 4 (ISCWSA / OWSG "MWD Rev.2", 2015:
    DECR and DBHR added, AMIL 220 nT, XYM1-4 0.1 deg), as in the ISCWSA error-model
    example workbook 1 for MWD Rev4.
``ISCWSA MWD Rev5.11``
    The ISCWSA MWD revision 5 model (OWSG tool code A001Mc "MWD+SRGM", revision 5.1,
    8 Oct 2020) as computed by the ISCWSA Rev 5.11 error-model example workbook 1:
    SAG replaced by SAGE (sin^(1/4) I), XYM3 and XYM4 by XYM3E and XYM4E (random, scaled by
    max(1, sqrt(10 m / course))), DECG by DEC-U, DEC-OS, DEC-OH, DEC-OI and DBHG by DBH-U,
    DBH-OS, DBH-OH, DBH-OI (the geomagnetic model's errors), and the two curvature terms
    XCLA and XCLH (misalignment of the minimum-curvature arc against the real hole, in
    position, per course; :data:`XCL_TORTUOSITY_RAD_PER_M`).  XYM2 propagates as
    systematic, as in the OWSG table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ...kernels import survey_weights as w

PROPAGATIONS = ("random", "systematic", "global")

#: Weighting "function" of the two Rev5 curvature terms (not a measurement error: they act
#: on the position of each course directly, see :mod:`.propagation`).
XCLA = -1
XCLH = -2

#: Default tortuosity of the Rev5 curvature terms [rad/m], as the Rev5 model's header states
#: it (1 deg/100 ft to the digits given).
XCL_TORTUOSITY_RAD_PER_M = 0.000572615


@dataclass(frozen=True)
class Term:
    """One error source of a model.

    Attributes
    ----------
    code : str
        ISCWSA code, e.g. ``"ABXY-TI1S"``.
    weight : int
        Weighting-function id (:mod:`drillctl.kernels.survey_weights`), or
        :data:`XCLA` / :data:`XCLH`.
    magnitude : float
        1 sigma in SI units (m, rad, m/s^2, nT, 1/m, or 1).
    propagation : str
        ``"random"``, ``"systematic"`` or ``"global"``.
    """

    code: str
    weight: int
    magnitude: float
    propagation: str

    @property
    def correlated(self) -> bool:
        """True when one value holds for every station (systematic or global)."""
        return self.propagation != "random"


_DEG = math.pi / 180.0
_R, _S, _G = "random", "systematic", "global"

# The sensor terms both revisions share: accelerometer biases [m/s^2] and scale factors,
# magnetometer biases [nT] and scale factors, axial interference [nT].
_SENSORS = (
    Term("ABXY-TI1S", w.ABXY_TI1, 0.004, _S),
    Term("ABXY-TI2S", w.ABXY_TI2, 0.004, _S),
    Term("ABZ", w.ABZ, 0.004, _S),
    Term("ASXY-TI1S", w.ASXY_TI1, 0.0005, _S),
    Term("ASXY-TI2S", w.ASXY_TI2, 0.0005, _S),
    Term("ASXY-TI3S", w.ASXY_TI3, 0.0005, _S),
    Term("ASZ", w.ASZ, 0.0005, _S),
    Term("MBXY-TI1S", w.MBXY_TI1, 70.0, _S),
    Term("MBXY-TI2S", w.MBXY_TI2, 70.0, _S),
    Term("MBZ", w.MBZ, 70.0, _S),
    Term("MSXY-TI1S", w.MSXY_TI1, 0.0016, _S),
    Term("MSXY-TI2S", w.MSXY_TI2, 0.0016, _S),
    Term("MSXY-TI3S", w.MSXY_TI3, 0.0016, _S),
    Term("MSZ", w.MSZ, 0.0016, _S),
    Term("AMIL", w.AMIL, 220.0, _S),
)

# Depth terms: reference [m], scale factor [-], stretch [1/m].
_DEPTH = (
    Term("DRFR", w.DREF, 0.35, _R),
    Term("DSFS", w.DSF, 0.00056, _S),
    Term("DSTG", w.DST, 2.5e-7, _G),
)

MWD_REV4 = _DEPTH + _SENSORS + (
    Term("DECG", w.AZ, 0.36 * _DEG, _G),
    Term("DECR", w.AZ, 0.1 * _DEG, _R),
    Term("DBHG", w.DBH, 5000.0 * _DEG, _G),     # 5000 deg nT
    Term("DBHR", w.DBH, 3000.0 * _DEG, _R),     # 3000 deg nT
    Term("SAG", w.SAG, 0.2 * _DEG, _S),
    Term("XYM1", w.XYM1, 0.1 * _DEG, _S),
    Term("XYM2", w.XYM2, 0.1 * _DEG, _S),
    Term("XYM3", w.XYM3, 0.1 * _DEG, _S),
    Term("XYM4", w.XYM4, 0.1 * _DEG, _S),
)

MWD_REV5_11 = _DEPTH + _SENSORS + (
    Term("DEC-U", w.AZ, 0.16 * _DEG, _G),
    Term("DEC-OS", w.AZ, 0.24 * _DEG, _G),
    Term("DEC-OH", w.AZ, 0.21 * _DEG, _G),
    Term("DEC-OI", w.AZ, 0.05 * _DEG, _G),
    Term("DECR", w.AZ, 0.1 * _DEG, _R),
    Term("DBH-U", w.DBH, 2350.0 * _DEG, _G),    # deg nT
    Term("DBH-OS", w.DBH, 3359.0 * _DEG, _G),
    Term("DBH-OH", w.DBH, 2840.0 * _DEG, _G),
    Term("DBH-OI", w.DBH, 356.0 * _DEG, _G),
    Term("DBHR", w.DBH, 3000.0 * _DEG, _R),
    Term("SAGE", w.SAGE, 0.2 * _DEG, _S),
    Term("XYM1", w.XYM1, 0.1 * _DEG, _S),
    Term("XYM2", w.XYM2, 0.1 * _DEG, _S),
    Term("XYM3E", w.XYM3E, 0.3 * _DEG, _R),
    Term("XYM4E", w.XYM4E, 0.3 * _DEG, _R),
    Term("XCLA", XCLA, 0.167, _R),
    Term("XCLH", XCLH, 0.167, _R),
)

#: Model name (``[survey.error_model] model``) -> its terms.
MODELS: dict[str, tuple[Term, ...]] = {
    "ISCWSA MWD Rev4": MWD_REV4,
    "ISCWSA MWD Rev5.11": MWD_REV5_11,
}
