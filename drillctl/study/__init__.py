"""Batch studies: design points (:mod:`.design`) and, on top of them, the runner."""

from .design import (
    DISTRIBUTIONS,
    METHODS,
    Design,
    DesignPoint,
    DesignPoints,
    Parameter,
    build_design,
    run_seed,
)

__all__ = [
    "DISTRIBUTIONS",
    "METHODS",
    "Design",
    "DesignPoint",
    "DesignPoints",
    "Parameter",
    "build_design",
    "run_seed",
]
