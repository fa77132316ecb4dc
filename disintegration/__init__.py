"""Pure pieces of the disintegration driver (no YADE): configuration, fronts, swelling bookkeeping, checkpoints.

``yade_scripts/disintegrate.py`` builds the scene and calls these; everything
here is numpy and tested without YADE.
"""

from .config import DEFAULTS, DisintegrationConfig, validate, z_for
from .front_adapters import ModelFront, PowerLawFront
from .macro import ParticleSwelling, StopRule, choose_interval, relaxation_converged

__all__ = [
    "DEFAULTS",
    "DisintegrationConfig",
    "ModelFront",
    "ParticleSwelling",
    "PowerLawFront",
    "StopRule",
    "choose_interval",
    "relaxation_converged",
    "validate",
    "z_for",
]
