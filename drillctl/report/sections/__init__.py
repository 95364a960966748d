"""The study report's section builders, one signature: ``build(ctx) -> Section | None``.

Each takes the :class:`~drillctl.report.context.ReportContext` of the study and returns the
section it shows, or None when the study does not ask its question (no plan: no well path;
no samples: no Monte Carlo).  The registry that orders them is
:data:`drillctl.report.registry.SECTIONS`.
"""
