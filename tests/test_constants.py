"""The pint-free conversion factors of drillctl.constants against pint's own conversion."""

from drillctl import constants
from drillctl.units import to_unit


def test_dls_factor_matches_pint():
    # pint converts through its own definition of the degree (pi/180 rad) and the foot:
    # the two computations agree to a few ulps (1e-15 relative covers both roundings)
    want = to_unit(1.0, "rad/ft", "deg/100ft")
    assert abs(constants.RAD_PER_FT_TO_DEG_PER_100FT - want) <= 1e-15 * want
    # and a value converted both ways is the same number of deg/100ft
    assert abs(to_unit(3.0e-4, "rad/ft", "deg/100ft")
               - 3.0e-4 * constants.RAD_PER_FT_TO_DEG_PER_100FT) <= 1e-15 * want


def test_every_factor_matches_pint():
    for (a, b), f in constants.FACTORS.items():
        want = to_unit(1.0, a, b)
        assert abs(f - want) <= 1e-15 * want, (a, b)
