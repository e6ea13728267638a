"""Controller parameters as data: names, units, bounds, the reference pipeline's stages, JSON I/O, load by name.

- :mod:`~coman_run_env.params.specs`: the parameter table (``SPECS``), the speed laws' form, the hip-reference rules.
- :mod:`~coman_run_env.params.reference`: the stages of the reference pipeline (ours, not the paper's).
- :mod:`~coman_run_env.params.parameter_set`: :class:`ControllerParams`, one set with its options and JSON form;
  ``ControllerParams.load("tracking")`` loads a shipped set by name.
- :mod:`~coman_run_env.params.upgrade`: a file of the older format 1 (flat reference options) in today's format.

Nothing here runs the controller: ``coman_run_env.control`` compiles a set into its kernel arrays.
"""

from __future__ import annotations

from ..fidelity import FIDELITIES
from .parameter_set import (
    FORMAT,
    FORMAT_VERSION,
    MIN_STANCE_RANGE,
    NUMERIC_OPTIONS,
    PAPER_MIN_STANCE,
    ControllerParams,
    NumericOption,
    shipped_set_path,
    shipped_sets,
)
from .reference import STAGES, CommandLead, LeadLimit, Stage, TauFeedback, parse_reference, reference_to_json
from .specs import (
    CONVENTIONS,
    GROUPS,
    PAPER_ERA_SEARCH_BOUNDS,
    REDUCED_BOUNDS,
    SPECS,
    SPEED,
    SPEED_LAWS,
    ParamSpec,
    ReducedBound,
    SpeedAdaptation,
    SpeedLaw,
    effective_hip_ref,
    effective_hip_ref_to_stored,
    speed_law_coefficients,
    speed_law_value,
    stored_hip_ref_to_effective,
)

__all__ = [
    "ParamSpec", "ControllerParams", "SPECS", "GROUPS", "FIDELITIES", "CONVENTIONS", "SPEED", "SPEED_LAWS",
    "SpeedAdaptation", "SpeedLaw", "ReducedBound", "REDUCED_BOUNDS", "PAPER_ERA_SEARCH_BOUNDS", "FORMAT",
    "FORMAT_VERSION", "MIN_STANCE_RANGE", "PAPER_MIN_STANCE", "NUMERIC_OPTIONS", "NumericOption", "shipped_sets",
    "shipped_set_path", "STAGES", "Stage", "CommandLead", "LeadLimit", "TauFeedback", "parse_reference",
    "reference_to_json",
    "stored_hip_ref_to_effective", "effective_hip_ref_to_stored", "effective_hip_ref", "speed_law_coefficients",
    "speed_law_value",
]
