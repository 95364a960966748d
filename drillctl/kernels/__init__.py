"""Compiled batch kernels: plain arrays in, plain arrays out.

Nothing here imports the rest of drillctl; :mod:`drillctl.packing` packs scenarios into
the arrays described in :mod:`drillctl.kernels.layout`, :mod:`drillctl.kernels.registry`
names each model's kernel and :mod:`drillctl.simulate` runs it.
"""
