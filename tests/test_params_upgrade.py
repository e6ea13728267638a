"""params.upgrade: a format-1 file (flat reference options) rewritten as the reference pipeline's stages."""

from __future__ import annotations

import json
import math

import pytest

from coman_run_env.params import CommandLead, ControllerParams, LeadLimit, TauFeedback
from coman_run_env.params.upgrade import main, upgrade_format_1

PAPER = ControllerParams.paper()


def _format_1(**options) -> dict:
    """The paper set as format 1 wrote it: the options at top level, the step (if any) in the provenance."""
    return {"format": "coman-run/controller-params", "format_version": 1, "fidelity": "paper", "v_c": 1.5,
            "hip_ref_convention": "paper-era", "cpg_input_variant": "paper-era", **options,
            "provenance": {"physics_step_s": 6.25e-05, "what": "cma-es mean"}, "values": PAPER.values()}


def _upgraded(**options) -> ControllerParams:
    return ControllerParams.from_dict(upgrade_format_1(_format_1(**options)))


def test_the_lead_bound_and_the_one_sided_tau_feedback_become_lead_limit_then_tau_feedback():
    p = _upgraded(v_ref_lead_max=0.05, tau_feedback_gain=1.0, tau_feedback_clip=0.1, tau_feedback_brake_clip=0.0)
    assert p.reference == (LeadLimit(max_lead=0.05), TauFeedback(gain=1.0, clip=0.1, brake_clip=0.0))
    assert p.values() == PAPER.values() and p.physics_step == 6.25e-05
    assert p.provenance == {"what": "cma-es mean"}


def test_the_stages_keep_the_format_1_controllers_order_and_defaults():
    p = _upgraded(tau_feedback_gain=1.75, v_ref_lead_max=0.05, command_lead_time=0.4)
    assert p.reference == (CommandLead(time=0.4, window=0.25, gap=None), LeadLimit(max_lead=0.05),
                           TauFeedback(gain=1.75, clip=0.2, brake_clip=0.2))
    assert _upgraded(command_lead_time=0.4, command_lead_window=0.4, command_lead_gap=0.0).reference == (
        CommandLead(time=0.4, window=0.4, gap=0.0),)


def test_options_at_their_format_1_defaults_give_the_paper_controller():
    p = _upgraded(v_ref_max=math.inf, tau_feedback_gain=0.0, command_lead_time=0.0, v_ref_lead_max=math.inf,
                  speed_estimate_time=0.5, tau_lead_time=0.8)
    assert p.reference == () and p == PAPER.with_options(physics_step=6.25e-05)


@pytest.mark.parametrize("option, value", [("v_ref_max", 1.575), ("v_ref_rise_rate", 0.1), ("v_ref_fall_rate", 0.1),
                                           ("v_ref_rise_lead_max", 0.05), ("tau_lead_gain", 1.0),
                                           ("speed_estimate_time", 0.8)])
def test_an_option_without_a_stage_today_is_refused_by_name(option, value):
    with pytest.raises(ValueError, match=f"{option} = {value!r} has no reference stage"):
        upgrade_format_1(_format_1(**{option: value}))


def test_a_file_that_is_not_format_1_or_has_unknown_fields_is_refused():
    with pytest.raises(ValueError, match="not a format-1"):
        upgrade_format_1(PAPER.to_dict())
    with pytest.raises(ValueError, match="unknown format-1 field.*v_ref_lag"):
        upgrade_format_1(_format_1(v_ref_lag=1.0))


def test_the_command_line_writes_a_set_that_loads(tmp_path, capsys):
    old, new = tmp_path / "old.json", tmp_path / "new.json"
    old.write_text(json.dumps(_format_1(v_ref_lead_max=0.05)), encoding="utf-8")
    main([str(old), str(new)])
    assert ControllerParams.load(new).reference == (LeadLimit(max_lead=0.05),)
    assert "lead_limit" in capsys.readouterr().out
