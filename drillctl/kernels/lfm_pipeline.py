"""The numba compiler pipeline of the LFM driver: nopython, plus copy propagation.

Why: numba inlines an ``inline="always"`` function (the per-step pieces of
:mod:`.lfm_steps`) by assigning each argument to a new variable (``param = arg``).  Every
array so copied gets a reference-count increment before the inlined body and a decrement
after it, and LLVM's refcount pruning removes the pair only when the body between them is
simple: no call that LLVM does not inline (``measure``, ``schedules``, ``take_station``,
``restart_lane``, ``redo_exact`` keep an error-return path), no view whose lifetime spans
branches.  The pieces of the step have both, so the increments stayed: 69 pairs per step
in the step loop against 2 in the single-function driver, measured 3.0x slower (Table 3,
interleaved, paired ratios 2.4-3.6).  :class:`PropagateCopies` runs numba's own copy
propagation and dead-code removal (``ir_utils.simplify``, what its parfor pass uses) on the
typed IR: the inlined bodies then use the driver's own variables, the copies and their
reference counts are gone (2 pairs per step in the step loop, as before the split), and the
arithmetic is untouched (bit-identical results: ``tests/test_lfm_identity.py``).

Tried before this (Table 3 case, ns per RK4 step, old and new drivers interleaved in one
process on the shared 2-core machine; ratios new/old, medians of paired runs):

* pieces inlined as they were (views and calls inside): 2.95x (2.4-3.6);
* pieces written with full indexing (no views) and the called helpers inlined too
  (``inline="always"``): each inlined level adds its own copies; more unpruned pairs in
  the step loop, not fewer (measurement piece 22 -> 26, schedule piece 12 -> 16; not
  timed);
* only the call-free pieces split (history writes, plan reference), the rest left in the
  driver, default pipeline: 0.99x (0.84-1.17) -- the reference counts are pruned there;
* all pieces, this pipeline: 1.00-1.03x (Table 3 1.020/1.031, depth domain 1.012/1.001,
  Smith predictor 1.006/1.021: medians of 9 and 11 interleaved runs, three-way with the
  partial split above, which measured 1.00-1.04x in the same series, i.e. the machine's
  noise); the worst series seen, under a load of 4, 1.03-1.2x.  Kept; the generated code
  has the refcount calls and the vector instructions (``ymm``, ``vdivpd``) of the
  single-function driver.

The numba internals used (``ir_utils.remove_dels``, ``ir_utils.simplify``, the
``pipeline_class`` option) are checked with numba 0.68.1; the compiled driver is cached like
every kernel (``cache=True``).
"""

from __future__ import annotations

from numba.core import ir_utils
from numba.core.compiler import CompilerBase, DefaultPassBuilder
from numba.core.compiler_machinery import FunctionPass, register_pass
from numba.core.typed_passes import NopythonTypeInference


@register_pass(mutates_CFG=True, analysis_only=False)
class PropagateCopies(FunctionPass):
    """Replace the uses of ``b`` after a copy ``b = a`` by ``a`` and drop the dead copies
    (typed IR, after type inference)."""

    _name = "drillctl_propagate_copies"

    def __init__(self):
        FunctionPass.__init__(self)

    def run_pass(self, state):
        ir_utils.remove_dels(state.func_ir.blocks)
        ir_utils.simplify(state.func_ir, state.typemap, state.calltypes, state.metadata)
        return True


class KernelCompiler(CompilerBase):
    """numba's nopython pipeline with :class:`PropagateCopies` after type inference (pass
    as ``njit(pipeline_class=KernelCompiler)``)."""

    def define_pipelines(self):
        pm = DefaultPassBuilder.define_nopython_pipeline(self.state)
        pm.add_pass_after(PropagateCopies, NopythonTypeInference)
        pm.finalize()
        return [pm]
