"""The reference pipeline compiled: one step function per stage kind, and the stage table that drives them.

The stages as data (fields, units, bounds, JSON) are in :mod:`coman_run_env.params.reference`. Here each stage kind
gets a kind code, a builder of its parameter block and state size, and a compiled step function
``step(p, s, ctx, coef)``: ``p`` its parameter block, ``s`` its state block, ``ctx`` the pipeline context
(:data:`CONTEXT`, read and written by the stages), ``coef`` the set's 24 speed-law coefficients.

A set's stages are packed into one flat table (:func:`stage_table`), appended to the controller's constants ``cp``:
``[n_stages, (header, parameters) per stage]``, each header a :data:`STAGE_HEADER` record. The controller runs the
table twice per tick through :func:`run_stages`: the reference stages before the speed laws, the τ stages after.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from coman_run_env.compiled import kernel

from ..layout import block
from ..params.reference import CommandLead, LeadLimit, Stage, TauFeedback
from . import muscles as M
from .speed_laws import speed_law_value

__all__ = ["CONTEXT", "STAGE_HEADER", "PHASE_REFERENCE", "PHASE_TAU", "stage_table", "run_stages", "slope_lead",
           "TAU_FLOOR", "command_lead_step", "lead_limit_step", "tau_feedback_step"]

DT = M.HILL.dt
TAU_FLOOR = 0.01
"""Smallest τ a τ stage may give [s] (never reached by the shipped sets)."""
PHASE_REFERENCE = 0       # stages acting on the reference, before the speed laws
PHASE_TAU = 1             # stages acting on τ, after the speed laws
_PHASES = {"reference": PHASE_REFERENCE, "tau": PHASE_TAU}

CONTEXT = block("reference_context")
RC_V, RC_V_HAT, RC_V_HAT_PREV, RC_TICK, RC_V_C, RC_TAU, RC_TAU_V, RC_ON_LAWS = CONTEXT.offsets()
RC_SIZE = CONTEXT.size
CONTEXT.export(globals(), "RC_", "RC_SIZE")

STAGE_HEADER = block("reference_stage_header")
SH_KIND, SH_PHASE, SH_N_PARAMS, SH_STATE_AT, SH_STATE_SIZE = STAGE_HEADER.offsets()
SH_SIZE = STAGE_HEADER.size
STAGE_HEADER.export(globals(), "SH_", "SH_SIZE")

KIND_COMMAND_LEAD = 1
KIND_TAU_FEEDBACK = 2
KIND_LEAD_LIMIT = 3


# ------------------------------------------------------------------------------------------------- command lead
def slope_lead(c, c_past, lead_time, window):
    """The lead on a command's slope [m/s]: T·(c − c_past)/h, with c = c(t), c_past = c(t − h) [m/s], T =
    ``lead_time`` [s], h = ``window`` [s]. Plain arithmetic: floats or numpy arrays (``shaped_reference``); compiled
    for the controller as :func:`_slope_lead`."""
    return lead_time * (c - c_past) / window


_slope_lead = kernel(slope_lead)


def _command_lead_block(stage: CommandLead) -> tuple[list[float], int]:
    """Parameters (T [s], window in ticks, gap [m/s] or ∞) and state size (the window's commands)."""
    ticks = max(int(round(stage.window / DT)), 1)
    gap = math.inf if stage.gap is None else stage.gap
    return [stage.time, float(ticks), gap], ticks


@kernel
def command_lead_step(p: np.ndarray, s: np.ndarray, ctx: np.ndarray, coef: np.ndarray) -> None:
    """:class:`~coman_run_env.params.reference.CommandLead`: ctx[v] += ℓ; ``s`` = the last n commands (ring)."""
    v = ctx[RC_V]
    k = int(ctx[RC_TICK])
    n = int(p[1])
    if k == 0:
        s[:n] = v                                   # c(t − h) = c(0) for t < h
    j = k % n
    c_past = s[j]                                   # the command n ticks ago
    s[j] = v
    lead = _slope_lead(v, c_past, p[0], n * DT)
    gap = p[2]
    if gap < math.inf and k > 0:                    # fades as the body arrives
        short = v - ctx[RC_V_HAT_PREV]              # the body's shortfall, previous tick's v̂
        if lead > 0.0:
            lead = min(lead, max(short + gap, 0.0))
        else:
            lead = max(lead, min(short - gap, 0.0))
    ctx[RC_V] = v + lead


# ------------------------------------------------------------------------------------------------- lead limit
def _lead_limit_block(stage: LeadLimit) -> tuple[list[float], int]:
    """Parameters (d [m/s]); no state."""
    return [stage.max_lead], 0


@kernel
def lead_limit_step(p: np.ndarray, s: np.ndarray, ctx: np.ndarray, coef: np.ndarray) -> None:
    """:class:`~coman_run_env.params.reference.LeadLimit`: ctx[v] ← min(ctx[v], v̂ + d), v̂ this tick's estimate."""
    ctx[RC_V] = min(ctx[RC_V], ctx[RC_V_HAT] + p[0])


# ------------------------------------------------------------------------------------------------- τ feedback
def _tau_feedback_block(stage: TauFeedback) -> tuple[list[float], int]:
    """Parameters (k [-], clip [m/s], brake clip [m/s]); no state."""
    return [stage.gain, stage.clip, stage.brake_clip], 0


@kernel
def tau_feedback_step(p: np.ndarray, s: np.ndarray, ctx: np.ndarray, coef: np.ndarray) -> None:
    """:class:`~coman_run_env.params.reference.TauFeedback`: τ += k·(τ(v) − τ(v − e)), floored at TAU_FLOOR."""
    if ctx[RC_ON_LAWS] > 0.5:
        v = ctx[RC_V]
        err = min(max(v - ctx[RC_V_HAT], -p[2]), p[1])
        tau_e = speed_law_value(coef, 0, v - err - ctx[RC_V_C])
        ctx[RC_TAU] = max(ctx[RC_TAU] + p[0] * (ctx[RC_TAU_V] - tau_e), TAU_FLOOR)


# ------------------------------------------------------------------------------------------------- the table
_KINDS = {CommandLead: (KIND_COMMAND_LEAD, _command_lead_block),
          LeadLimit: (KIND_LEAD_LIMIT, _lead_limit_block),
          TauFeedback: (KIND_TAU_FEEDBACK, _tau_feedback_block)}


@kernel
def _step(kind: int, p: np.ndarray, s: np.ndarray, ctx: np.ndarray, coef: np.ndarray) -> None:
    """Dispatch one stage to the step function of its kind."""
    if kind == KIND_COMMAND_LEAD:
        command_lead_step(p, s, ctx, coef)
    elif kind == KIND_LEAD_LIMIT:
        lead_limit_step(p, s, ctx, coef)
    elif kind == KIND_TAU_FEEDBACK:
        tau_feedback_step(p, s, ctx, coef)


def stage_table(stages: Sequence[Stage]) -> tuple[np.ndarray, int]:
    """(the stage table of ``stages``, the size of their state block): see the module docstring."""
    table: list[float] = [float(len(stages))]
    at = 0
    for stage in stages:
        try:
            kind, encode = _KINDS[type(stage)]
        except KeyError:
            raise TypeError(f"no compiled step for reference stage {stage!r}") from None
        params, size = encode(stage)
        header = np.zeros(SH_SIZE)
        header[[SH_KIND, SH_PHASE, SH_N_PARAMS, SH_STATE_AT, SH_STATE_SIZE]] = (
            kind, _PHASES[stage.ACTS_ON], len(params), at, size)
        table += [*header, *params]
        at += size
    return np.array(table, dtype=np.float64), at


@kernel
def run_stages(phase: int, table: np.ndarray, state: np.ndarray, ctx: np.ndarray, coef: np.ndarray) -> None:
    """Run the stages of ``phase`` in table order on ``ctx`` (``state`` = the pipeline state block)."""
    i = 1
    for _ in range(int(table[0])):
        n_p = int(table[i + SH_N_PARAMS])
        if int(table[i + SH_PHASE]) == phase:
            s0 = int(table[i + SH_STATE_AT])
            p = table[i + SH_SIZE: i + SH_SIZE + n_p]
            _step(int(table[i + SH_KIND]), p, state[s0: s0 + int(table[i + SH_STATE_SIZE])], ctx, coef)
        i += SH_SIZE + n_p
