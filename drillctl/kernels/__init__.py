"""Compiled batch kernels: plain arrays in, plain arrays out.

Nothing here imports the rest of drillctl; :mod:`drillctl.simulate` packs scenarios into
the arrays described in :mod:`drillctl.kernels.layout`.
"""
