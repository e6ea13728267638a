"""The reference pipeline's compiled stages, one at a time, and the stage table that drives them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from coman_run_env.control.reference import (
    CONTEXT,
    PHASE_REFERENCE,
    PHASE_TAU,
    STAGE_HEADER,
    TAU_FLOOR,
    command_lead_step,
    lead_limit_step,
    run_stages,
    slope_lead,
    stage_table,
    tau_feedback_step,
)
from coman_run_env.control.speed_laws import speed_law_value
from coman_run_env.params import CommandLead, ControllerParams, LeadLimit, TauFeedback, parse_reference

COEF = ControllerParams.paper().speed_law_coefficients()
V_C = 1.5


def _context(v: float, v_hat: float, tick: int, tau: float | None = None, on_laws: bool = True,
             v_hat_prev: float | None = None) -> np.ndarray:
    """A pipeline context: ``v_hat`` this tick's estimate, ``v_hat_prev`` the previous tick's (default: the same)."""
    ctx = np.zeros(CONTEXT.size)
    view = CONTEXT.view
    view(ctx, "v")[0], view(ctx, "v_hat")[0], view(ctx, "tick")[0], view(ctx, "v_c")[0] = v, v_hat, tick, V_C
    view(ctx, "v_hat_prev")[0] = v_hat if v_hat_prev is None else v_hat_prev
    tau_v = speed_law_value(COEF, 0, v - V_C) if tau is None else tau
    view(ctx, "tau")[0] = view(ctx, "tau_v")[0] = tau_v
    view(ctx, "on_laws")[0] = 1.0 if on_laws else 0.0
    return ctx


def _lead(commands, stage: CommandLead, v_hat=None) -> np.ndarray:
    """The command lead's output for each command, one tick each (v̂ = the command itself unless given)."""
    table, n_state = stage_table([stage])
    p = table[1 + STAGE_HEADER.size:]
    s = np.zeros(n_state)
    out = []
    for k, c in enumerate(commands):
        ctx = _context(c, c if v_hat is None else v_hat[k], k)
        command_lead_step(p, s, ctx, COEF)
        out.append(CONTEXT.view(ctx, "v")[0])
    return np.array(out)


def _limited(stage: LeadLimit, v: float, v_hat: float, v_hat_prev: float | None = None) -> float:
    table, n_state = stage_table([stage])
    assert n_state == 0
    ctx = _context(v, v_hat, 100, v_hat_prev=v_hat_prev)
    lead_limit_step(table[1 + STAGE_HEADER.size:], np.zeros(0), ctx, COEF)
    return CONTEXT.view(ctx, "v")[0]


def _tau(stage: TauFeedback, v: float, v_hat: float, on_laws: bool = True) -> float:
    table, _ = stage_table([stage])
    ctx = _context(v, v_hat, 100, on_laws=on_laws)
    tau_feedback_step(table[1 + STAGE_HEADER.size:], np.zeros(0), ctx, COEF)
    return CONTEXT.view(ctx, "tau")[0]


def test_a_command_lead_adds_the_commands_slope_over_its_window_and_passes_a_constant_unchanged():
    t = np.arange(2500) * 1e-3
    c = 1.5 + 0.2 * np.clip(t - 1.0, 0.0, None)                    # a 0.2 m/s² ramp from t = 1 s
    ref = _lead(c, CommandLead(time=0.5, window=0.3))
    np.testing.assert_array_equal(ref[:1001], c[:1001])
    np.testing.assert_allclose(ref[1300:], c[1300:] + 0.5 * 0.2, rtol=0, atol=1e-12)
    assert ref[1100] == c[1100] + 0.5 * (c[1100] - c[800]) / (300 * 1e-3)


def test_a_command_lead_is_what_shaped_reference_computes_offline():
    from coman_run_env.task.speed_profiles import piecewise_random, shaped_reference

    cmd = piecewise_random(seed=7, duration=8.0)
    t = np.arange(8000) * 1e-3
    online = _lead(np.asarray(cmd(t)), CommandLead(time=0.4, window=0.4))
    offline = np.asarray(shaped_reference(cmd, lead=0.4, slope_window=0.4)(t))
    assert np.ptp(np.asarray(cmd(t))) > 0.05
    np.testing.assert_allclose(online, offline, rtol=0, atol=1e-12)


def test_a_zero_gap_lets_the_lead_act_only_while_the_body_trails_the_command():
    t = np.arange(3000) * 1e-3
    c = np.clip(1.3 + 0.3 * (t - 1.0), 1.3, 1.6)
    v_hat = 1.3 + 0.5 * (c - 1.3)                                  # a body that trails the command
    ref = _lead(c, CommandLead(time=0.4, window=0.4, gap=0.0), v_hat)
    lead = ref[1:] - c[1:]
    room = np.maximum(c[1:] - v_hat[:-1], 0.0)                     # the previous tick's shortfall
    assert np.all(lead >= 0.0) and np.all(lead <= room + 1e-15)
    assert np.any(lead == room) and np.any(lead > 0.0) and np.any(lead < room)
    np.testing.assert_array_equal(_lead(c, CommandLead(time=0.4, window=0.4, gap=0.0), c + 1.0)[1:], c[1:])


def test_the_slope_lead_is_the_lead_time_times_the_slope():
    assert slope_lead(1.6, 1.5, 0.4, 0.2) == 0.4 * (1.6 - 1.5) / 0.2
    np.testing.assert_allclose(slope_lead(np.array([1.5, 1.6]), np.array([1.5, 1.5]), 1.0, 0.5), [0.0, 0.2],
                               rtol=1e-12, atol=0)


def test_tau_feedback_shortens_tau_for_a_slow_body_and_lengthens_it_for_a_fast_one():
    tau_v = speed_law_value(COEF, 0, 1.45 - V_C)
    fb = TauFeedback(gain=1.0)
    assert _tau(fb, 1.45, 1.35) < tau_v < _tau(fb, 1.45, 1.55)
    e = 0.2                                                        # clipped at 0.2 m/s
    assert _tau(fb, 1.45, 1.0) == max(tau_v + (tau_v - speed_law_value(COEF, 0, 1.45 - e - V_C)), TAU_FLOOR)
    assert _tau(fb, 1.45, 1.45) == tau_v


def test_tau_feedback_with_a_zero_brake_clip_never_lengthens_tau_and_leaves_overridden_laws_alone():
    tau_v = speed_law_value(COEF, 0, 1.45 - V_C)
    assert _tau(TauFeedback(gain=2.0, brake_clip=0.0), 1.45, 1.7) == tau_v
    assert _tau(TauFeedback(gain=2.0), 1.45, 1.2, on_laws=False) == tau_v


def test_the_stage_table_lists_each_stage_with_its_phase_parameters_and_state():
    table, n_state = stage_table([CommandLead(time=0.4, window=0.4, gap=0.0), TauFeedback(gain=1.75)])
    assert table[0] == 2 and n_state == 400
    h = STAGE_HEADER.size
    lead, fb = table[1:1 + h], table[1 + h + 3:1 + 2 * h + 3]
    assert lead[STAGE_HEADER.offset("phase")] == PHASE_REFERENCE and fb[STAGE_HEADER.offset("phase")] == PHASE_TAU
    assert list(table[1 + h:1 + h + 3]) == [0.4, 400.0, 0.0] and list(table[1 + 2 * h + 3:]) == [1.75, 0.2, 0.2]
    assert fb[STAGE_HEADER.offset("state_size")] == 0 and stage_table([])[0].tolist() == [0.0]
    assert stage_table([CommandLead(time=0.4)])[0][-1] == math.inf      # no gap: no bound


def test_run_stages_runs_only_the_stages_of_the_phase_it_is_given():
    table, n_state = stage_table([CommandLead(time=1.0, window=0.001), TauFeedback(gain=1.0)])
    state = np.zeros(n_state)
    ctx = _context(1.4, 1.2, 0)
    run_stages(PHASE_REFERENCE, table, state, ctx, COEF)
    tau_before = CONTEXT.view(ctx, "tau")[0]
    ctx[CONTEXT.slice("tick")] = 1
    ctx[CONTEXT.slice("v")] = 1.5                                  # a jump of 0.1 m/s in one tick
    run_stages(PHASE_REFERENCE, table, state, ctx, COEF)
    assert CONTEXT.view(ctx, "v")[0] == pytest.approx(1.5 + 0.1 / 1e-3)
    assert CONTEXT.view(ctx, "tau")[0] == tau_before               # the τ stage did not run
    run_stages(PHASE_TAU, table, state, ctx, COEF)
    assert CONTEXT.view(ctx, "tau")[0] != tau_before


def test_a_lead_limit_caps_the_reference_at_the_speed_estimate_plus_its_lead_and_never_raises_it():
    stage = LeadLimit(max_lead=0.05)
    assert _limited(stage, 1.6, 1.4) == 1.4 + 0.05                 # a reference far above the body is cut
    assert _limited(stage, 1.42, 1.4) == 1.42                      # within the lead: unchanged
    assert _limited(stage, 1.2, 1.4) == 1.2                        # below the body: unchanged, never raised
    assert _limited(LeadLimit(max_lead=0.2), 1.6, 1.3) == 1.3 + 0.2


def test_a_lead_limit_reads_this_ticks_speed_estimate_not_the_previous_ones():
    assert _limited(LeadLimit(max_lead=0.05), 1.6, 1.4, v_hat_prev=1.2) == 1.4 + 0.05


def test_a_command_lead_then_a_lead_limit_cut_the_led_reference_in_list_order():
    """The format-1 controller's order: the lead on the command's slope first, then the bound on v̂."""
    stages = [CommandLead(time=1.0, window=0.001), LeadLimit(max_lead=0.05)]
    table, n_state = stage_table(stages)
    state = np.zeros(n_state)
    ctx = _context(1.4, 1.4, 0)
    run_stages(PHASE_REFERENCE, table, state, ctx, COEF)
    assert CONTEXT.view(ctx, "v")[0] == 1.4
    ctx[CONTEXT.slice("tick")] = 1
    ctx[CONTEXT.slice("v")] = 1.401                                # the lead alone would ask for 1.401 + 1.0
    run_stages(PHASE_REFERENCE, table, state, ctx, COEF)
    assert CONTEXT.view(ctx, "v")[0] == 1.4 + 0.05


@pytest.mark.parametrize("bad", [0.0, -0.05, 1.5, math.inf, math.nan, "0.05", True])
def test_a_lead_limit_needs_a_lead_in_its_bounds(bad):
    with pytest.raises(ValueError, match="lead_limit.*max_lead"):
        LeadLimit(max_lead=bad)


def test_a_lead_limit_is_a_reference_stage_in_json_and_must_come_before_the_tau_stages():
    stages = parse_reference([{"stage": "lead_limit", "max_lead": 0.05}, {"stage": "tau_feedback", "gain": 1.0}])
    assert stages == (LeadLimit(max_lead=0.05), TauFeedback(gain=1.0))
    table, _ = stage_table(stages)
    assert table[1 + STAGE_HEADER.offset("phase")] == PHASE_REFERENCE
    assert list(table[1 + STAGE_HEADER.size: 2 + STAGE_HEADER.size]) == [0.05]
    with pytest.raises(ValueError, match="before those acting on τ"):
        parse_reference([{"stage": "tau_feedback", "gain": 1.0}, {"stage": "lead_limit", "max_lead": 0.05}])


def test_in_a_run_the_lead_limit_keeps_the_reference_within_its_lead_of_the_speed_estimate():
    """tracking_cma.json (lead_limit 0.05 m/s) under a fast rise of the command from 1.3 to 1.7 m/s: at every 10 ms
    trace sample the reference fed to the laws is at most v̂ + 0.05 m/s, and the bound binds (holds the reference
    below the command) for part of the rise. Without the stage (tracking.json) the reference runs 0.5 m/s above."""
    from coman_run_env import ControllerParams
    from coman_run_env.simulation import Simulation
    from coman_run_env.task.speed_profiles import ramp

    sim = Simulation(ControllerParams.load("tracking_cma"), seed=5, duration=6.0)
    command = ramp(3.0, 3.8, 1.3, 1.7)
    max_lead, binding = 0.05, 0
    sim.advance_profile(command, 3000)
    for _ in range(200):                     # 3 … 5 s, one trace sample (the window's last tick) per call
        sim.advance_profile(command, 10)
        assert not sim.done
        v_ref = sim.trace()["v_ref"][-1]
        excess = v_ref - (sim.speed_estimate + max_lead)
        assert excess <= 1e-12, f"t = {sim.t:.3f} s: reference {v_ref:.4f} above v̂ + lead by {excess:.3g}"
        binding += abs(excess) <= 1e-12 and float(command(sim.t)) > v_ref + 1e-6
    assert binding > 10
