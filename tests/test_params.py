"""ControllerParams: table, bounds, speed laws, [0, 1] mapping, JSON I/O and its validation errors."""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coman_run_env import assets_dir
from coman_run_env import layout as L
from coman_run_env.control.controller import CP_MIN_STANCE
from coman_run_env.params import (
    GROUPS,
    SPECS,
    ControllerParams,
    effective_hip_ref,
    effective_hip_ref_to_stored,
    stored_hip_ref_to_effective,
)

PAPER = ControllerParams.paper()

# OPTIMIZED_PARAMS.md §4, PAPER set (v_c = 1.5): tabulated effective values, printed to 5 significant digits.
EFFECTIVE_TABLE = {
    1.25: (0.056149, 7.5021, 7.1518, 7.284, 1.3687, 12.364, 3.7452, 5.1171),
    1.50: (0.05286, 6.6361, 9.5033, 5.9935, 2.5368, 10.804, 4.6046, 6.9135),
    1.70: (0.048705, 5.9434, 16.872, 7.2382, 3.4714, 9.5556, 5.8242, 8.3506),
}


def _last_digit(x: float) -> float:
    """One unit of the last printed digit of a table entry: the table is printed to 5 significant digits and
    sometimes truncated rather than rounded (K_HAM = 5.99355253 is printed 5.9935): printing error < 1 unit."""
    s = repr(x)
    decimals = len(s.split(".")[1]) if "." in s else 0
    return 10.0 ** (-decimals) + 1e-12


def test_every_spec_has_name_unit_bounds_and_group():
    names = [s.name for s in SPECS]
    assert len(names) == len(set(names))
    for s in SPECS:
        assert s.group in GROUPS
        assert s.unit and s.paper_name and s.code_name and s.doc
        assert "-" not in s.name
        assert s.lower < s.upper


def test_paper_set_lies_inside_the_bounds_and_equals_the_defaults():
    for s in SPECS:
        v = PAPER[s.name]
        assert s.lower <= v <= s.upper, s.name
        assert v == s.default, s.name


def test_paper_set_options_are_paper_era():
    assert PAPER.fidelity == "paper"
    assert PAPER.v_c == 1.5
    assert PAPER.hip_ref_convention == "paper-era" and PAPER.cpg_input_variant == "paper-era"
    assert "source" in PAPER.provenance


def test_group_sizes_match_the_pack():
    assert len(PAPER.names("cpg")) == 13
    assert len(PAPER.names("speed_law")) == 20
    assert PAPER.names("constant") == ["theta_ref", "phi_h_ref", "k_phi_k"]
    assert len(PAPER.names("dead")) == 7
    assert tuple(PAPER.names("init")) == L.INIT_FIELDS
    assert len(PAPER.names()) == len(SPECS)


def test_bounds_follow_paper_era_code_else_table_ii():
    assert PAPER.bounds("gamma_b") == (2.35, 2.55)          # paper-era code
    assert PAPER.bounds("K_tau") == (0.01, 0.1)             # paper-era code, not Table II's [0.042, 0.052]
    assert PAPER.bounds("beta_a") == (4.5, 6.5)             # Table II (not in the paper-era setup)
    assert PAPER.bounds("eta_g") == (3.0, 5.5)
    assert PAPER.bounds("phi_h_ref") == (-0.3, 0.0)         # P_theta_hip in [0, 0.3] as effective value
    assert PAPER.bounds("q_knee_l") == (0.35, 1.75)         # Table I
    assert PAPER.bounds("vz_w") == (-0.5, 0.5)


def test_hip_reference_is_stored_as_its_effective_value():
    assert PAPER["phi_h_ref"] == pytest.approx(-0.28365856)
    assert stored_hip_ref_to_effective(0.28365856) == pytest.approx(-0.28365856)
    assert stored_hip_ref_to_effective(0.001) == -0.005            # paper-era clamp −max(P, 0.005)
    assert stored_hip_ref_to_effective(0.136, "head") == 0.136
    assert effective_hip_ref_to_stored(-0.2) == 0.2
    assert effective_hip_ref(-0.001) == -0.005
    assert effective_hip_ref(0.1, "head") == 0.1
    with pytest.raises(ValueError, match="hip_ref_convention"):
        stored_hip_ref_to_effective(0.1, "weird")


def test_init_state_is_the_table_i_code_values():
    s = PAPER.init_state()
    assert tuple(s) == L.INIT_FIELDS
    assert s["vx_w"] == 1.5 and s["z_w"] == 0.51223863 and s["dq_ankle_l"] == 4.18894087


@pytest.mark.parametrize("v_ref", sorted(EFFECTIVE_TABLE))
def test_every_speed_law_matches_the_tabulated_effective_values(v_ref):
    got = PAPER.speed_laws(v_ref, n_strikes=6)
    for name, g, want in zip(L.SPEED_LAW_NAMES, got, EFFECTIVE_TABLE[v_ref], strict=True):
        assert abs(g - want) <= _last_digit(want), (name, v_ref, g, want)


def test_speed_laws_use_constant_terms_before_the_sixth_strike():
    consts = np.array([PAPER[n] for n in ("K_tau", "K_HFL1", "K_HFL2", "K_HAM", "K_G_VAS", "K_G_GAS", "K_G_SOL",
                                          "K_G_ST")])
    for n_s in range(6):
        np.testing.assert_array_equal(PAPER.speed_laws(1.7, n_strikes=n_s), consts)
    assert not np.array_equal(PAPER.speed_laws(1.7, n_strikes=6), consts)


def test_speed_laws_are_clamped_at_zero():
    p = PAPER.replace(K_G_GAS=0.0, L_G_GAS=-20.0)
    assert p.speed_laws(1.7)[L.SPEED_LAW_NAMES.index("G_GAS")] == 0.0
    assert p.speed_laws(1.3)[L.SPEED_LAW_NAMES.index("G_GAS")] == pytest.approx(4.0)


def test_speed_law_centre_is_an_option():
    head = PAPER.with_options(v_c=1.6)
    np.testing.assert_allclose(head.speed_laws(1.6), PAPER.speed_laws(1.5))


def test_effective_constants_apply_the_clamps():
    p = PAPER.replace(theta_ref=-0.04, phi_h_ref=-0.001, k_phi_k=0.0)
    c = p.effective_constants()
    assert c["theta_ref"] == 0.005 and c["phi_h_ref"] == -0.005 and c["k_phi_k"] == 0.0
    assert p.with_options(hip_ref_convention="head").effective_constants()["phi_h_ref"] == -0.001


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(0.0, 1.0), min_size=len(SPECS), max_size=len(SPECS)))
def test_unit_mapping_round_trips(x):
    names = PAPER.names()
    p = PAPER.from_unit(np.array(x), names)
    np.testing.assert_allclose(p.to_unit(names), x, atol=1e-12)
    for n in names:
        lo, hi = p.bounds(n)
        assert lo <= p[n] <= hi


def test_unit_mapping_is_the_linear_rule():
    lo, hi = PAPER.bounds("K_HFL2")
    assert PAPER.to_unit(["K_HFL2"])[0] == pytest.approx((PAPER["K_HFL2"] - lo) / (hi - lo))
    assert PAPER.from_unit(np.array([0.25]), ["K_HFL2"])["K_HFL2"] == pytest.approx(lo + 0.25 * (hi - lo))


@pytest.mark.parametrize("bad", [-0.01, 1.01, math.nan])
def test_from_unit_rejects_values_outside_the_unit_interval(bad):
    with pytest.raises(ValueError, match="d_si"):
        PAPER.from_unit(np.array([bad]), ["d_si"])


def test_replace_validates_and_names_the_field():
    with pytest.raises(ValueError, match="nope"):
        PAPER.replace(nope=1.0)
    with pytest.raises(ValueError, match="K_tau.*not finite"):
        PAPER.replace(K_tau=math.inf)
    with pytest.raises(ValueError, match="K_tau.*outside"):
        PAPER.replace(K_tau=0.5)
    assert PAPER.replace(K_tau=0.05)["K_tau"] == 0.05
    assert PAPER["K_tau"] == 0.05286006          # original unchanged


def test_params_are_immutable():
    with pytest.raises(AttributeError):
        PAPER.v_c = 1.6
    with pytest.raises(ValueError):
        PAPER._values[0] = 1.0


def test_json_round_trip(tmp_path):
    p = PAPER.replace(K_HAM=4.0).with_options(fidelity="fast", v_c=1.6, cpg_input_variant="head")
    f = tmp_path / "x.json"
    p.save(f, provenance={"note": "test"})
    q = ControllerParams.load(f)
    assert q == p.with_options(provenance={"note": "test"})
    assert q.provenance == {"note": "test"}
    assert q.fidelity == "fast" and q.v_c == 1.6 and q.cpg_input_variant == "head"


def test_speed_limit_round_trips_and_is_absent_from_files_without_one(tmp_path):
    assert PAPER.v_ref_max == math.inf and "v_ref_max" not in PAPER.to_dict()
    p = PAPER.with_options(v_ref_max=1.575)
    assert p != PAPER and p.to_dict()["v_ref_max"] == 1.575
    f = tmp_path / "x.json"
    p.save(f)
    q = ControllerParams.load(f)
    assert q.v_ref_max == 1.575 and q == p.with_options(provenance=q.provenance)
    assert q.replace(K_HAM=4.0).v_ref_max == 1.575                 # replace() keeps the options
    assert q.with_options(v_ref_max=math.inf).to_dict().keys() == PAPER.to_dict().keys()


@pytest.mark.parametrize("option", ["v_ref_max", "v_ref_rise_rate", "v_ref_fall_rate", "v_ref_lead_max",
                                    "v_ref_rise_lead_max"])
@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, "1.6", True])
def test_reference_limits_must_be_positive_numbers(option, bad, tmp_path):
    with pytest.raises(ValueError, match=option):
        PAPER.with_options(**{option: bad})
    d = PAPER.to_dict()
    d[option] = bad
    with pytest.raises(ValueError, match=option):
        ControllerParams.load(_write(tmp_path, d))


@pytest.mark.parametrize("base, option, value", [
    ({"v_ref_max": 1.575}, "v_ref_rise_rate", 0.04),
    ({"v_ref_rise_rate": 0.04}, "v_ref_fall_rate", 0.05),
    ({"v_ref_max": 1.575}, "v_ref_lead_max", 0.05),
    ({"v_ref_lead_max": 0.1}, "v_ref_rise_lead_max", 0.05),
])
def test_a_reference_option_round_trips_and_is_part_of_equality(base, option, value, tmp_path):
    p = PAPER.with_options(**base, **{option: value})
    f = tmp_path / "x.json"
    p.save(f)
    q = ControllerParams.load(f)
    assert getattr(q, option) == value and all(getattr(q, k) == v for k, v in base.items())
    assert q == p and q != PAPER.with_options(**base) and hash(q) == hash(p)
    assert getattr(q.replace(K_HAM=4.0), option) == value                # replace() keeps it
    assert q.with_options(**{option: math.inf}) == PAPER.with_options(**base)
    assert option not in PAPER.to_dict() and getattr(PAPER, option) == math.inf


def test_min_stance_defaults_to_the_papers_and_is_written_only_when_changed(tmp_path):
    assert PAPER.min_stance == 0.2 and "min_stance" not in PAPER.to_dict()
    p = PAPER.with_options(min_stance=0.18)
    f = tmp_path / "x.json"
    p.save(f)
    q = ControllerParams.load(f)
    assert q.min_stance == 0.18 and q.to_dict()["min_stance"] == 0.18
    assert q == p and q != PAPER and hash(q) == hash(p)
    assert q.replace(K_HAM=4.0).min_stance == 0.18                        # replace() keeps it
    assert q.with_options(min_stance=0.2) == PAPER
    assert ControllerParams.from_dict(q.to_dict()).as_kernel_array()[CP_MIN_STANCE] == 0.18


@pytest.mark.parametrize("bad", [0.0, 0.04, 0.51, -0.2, math.nan, math.inf, "0.2", True])
def test_min_stance_must_be_a_duration_in_its_range(bad, tmp_path):
    with pytest.raises(ValueError, match="min_stance"):
        PAPER.with_options(min_stance=bad)
    d = PAPER.to_dict()
    d["min_stance"] = bad
    with pytest.raises(ValueError, match="min_stance"):
        ControllerParams.load(_write(tmp_path, d))


def test_shipped_tracking_sets_share_values_and_differ_only_in_their_reference_limits():
    d = assets_dir() / "params"
    robust, tracking, gentle, smooth, slow, lead05, lead03, gate05 = (
        ControllerParams.load(d / f) for f in ("tracking_robust.json", "tracking_s7.json", "tracking_gentle.json",
                                               "tracking_smooth.json", "tracking_slow.json", "tracking_lead05.json",
                                               "tracking_lead03.json", "tracking_gate05.json"))
    assert (robust.values() == tracking.values() == gentle.values() == smooth.values() == slow.values()
            == lead05.values() == lead03.values() == gate05.values())

    def limits(p):
        return (p.v_ref_max, p.v_ref_rise_rate, p.v_ref_fall_rate, p.v_ref_lead_max, p.v_ref_rise_lead_max)

    inf = math.inf
    assert limits(robust) == (inf, inf, inf, inf, inf)
    assert limits(tracking) == (1.575, inf, inf, inf, inf)
    assert limits(gentle) == (1.575, 0.04, inf, inf, inf)
    assert limits(smooth) == (1.575, 0.04, 0.04, inf, inf)
    assert limits(slow) == (1.575, 0.025, inf, inf, inf)
    assert limits(lead05) == (1.575, inf, inf, 0.05, inf)
    assert limits(lead03) == (1.575, inf, inf, 0.03, inf)
    assert limits(gate05) == (1.575, inf, inf, inf, 0.05)
    # the matched-budget pair under the 62.5 µs physics step (CMA-ES, session 14; PSO, session 15), both from the
    # same start with its lead bound and τ feedback kept; the default set of sessions 15–17 is the PSO one without the
    # lead bound and with a two-sided feedback on τ (tracking_s15.json)
    s15, s14, pso = (ControllerParams.load(d / f) for f in ("tracking_s15.json", "tracking_s14.json",
                                                            "tracking_pso_s15.json"))
    assert s15.values() == pso.values() and pso.values() != s14.values() != tracking.values()
    for p in (pso, s14):
        assert limits(p) == (inf, inf, inf, 0.05, inf)
        assert (p.tau_feedback_gain, p.tau_feedback_clip, p.tau_feedback_brake_clip) == (1.0, 0.1, 0.0)
    assert limits(s15) == (inf, inf, inf, inf, inf)
    assert (s15.tau_feedback_gain, s15.tau_feedback_clip, s15.tau_feedback_brake_clip) == (1.0, 0.2, 0.2)
    assert s15.provenance["physics_step_s"] == s14.provenance["physics_step_s"] == 62.5e-6
    # session 16: tracking_s15.json with a lead on the command's slope (unbounded, and bounded by the body's shortfall),
    # and with a stronger feedback on τ
    lead, fb15, s16 = (ControllerParams.load(d / f) for f in ("tracking_cmdlead_s16.json", "tracking_fb15_s16.json",
                                                                "tracking_s16.json"))
    assert lead.values() == fb15.values() == s16.values() == s15.values()
    assert s16 == lead.with_options(command_lead_gap=0.0, provenance=s16.provenance)
    assert lead == s15.with_options(command_lead_time=0.4, command_lead_window=0.4, provenance=lead.provenance)
    assert fb15 == s15.with_options(tau_feedback_gain=1.5, provenance=fb15.provenance)
    # session 18: the default set is tracking_s18.json, tracking_s16.json's options with a τ-feedback gain of 1.75 on
    # values re-optimised by CMA-ES (the stress objective, robust space)
    current, s18 = ControllerParams.load(d / "tracking.json"), ControllerParams.load(d / "tracking_s18.json")
    assert current == s18.with_options(provenance=current.provenance)
    assert s18.values() != s16.values()
    assert s18.with_options(tau_feedback_gain=1.0, provenance=s16.provenance).replace(**s16.values()) == s16
    assert s18.provenance["physics_step_s"] == 62.5e-6 and s18.provenance["session"] == 18


def _write(tmp_path, d):
    f = tmp_path / "p.json"
    f.write_text(json.dumps(d))
    return f


def _paper_dict():
    return PAPER.to_dict()


def test_load_rejects_unknown_names(tmp_path):
    d = _paper_dict()
    d["values"]["G_FOO"] = 1.0
    with pytest.raises(ValueError, match="G_FOO"):
        ControllerParams.load(_write(tmp_path, d))


def test_load_rejects_missing_names(tmp_path):
    d = _paper_dict()
    del d["values"]["d_si"]
    with pytest.raises(ValueError, match="missing.*d_si"):
        ControllerParams.load(_write(tmp_path, d))


def test_load_accepts_missing_dead_parameters(tmp_path):
    d = _paper_dict()
    for n in PAPER.names("dead"):
        del d["values"][n]
    assert ControllerParams.load(_write(tmp_path, d)) == PAPER.with_options(provenance=d["provenance"])


def test_load_rejects_non_finite_values(tmp_path):
    d = _paper_dict()
    d["values"]["eta_a"] = math.nan               # json writes NaN, which Python's json reads back
    with pytest.raises(ValueError, match="eta_a.*not finite"):
        ControllerParams.load(_write(tmp_path, d))
    d["values"]["eta_a"] = "5.5"
    with pytest.raises(ValueError, match="eta_a.*number"):
        ControllerParams.load(_write(tmp_path, d))


def test_load_rejects_out_of_bounds_values(tmp_path):
    d = _paper_dict()
    d["values"]["S0_VAS_st"] = 0.9
    with pytest.raises(ValueError, match="S0_VAS_st.*outside"):
        ControllerParams.load(_write(tmp_path, d))


def test_load_rejects_missing_or_unknown_fidelity(tmp_path):
    d = _paper_dict()
    del d["fidelity"]
    with pytest.raises(ValueError, match="fidelity.*missing"):
        ControllerParams.load(_write(tmp_path, d))
    d["fidelity"] = "ultra"
    with pytest.raises(ValueError, match="fidelity.*ultra"):
        ControllerParams.load(_write(tmp_path, d))


def test_load_warns_for_a_file_made_for_another_fidelity(tmp_path):
    f = _write(tmp_path, _paper_dict())
    with pytest.warns(UserWarning, match="fidelity 'paper'.*'fast'"):
        p = ControllerParams.load(f, fidelity="fast")
    assert p.fidelity == "paper"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ControllerParams.load(f, fidelity="paper")


def test_load_rejects_bad_options_and_unknown_top_level_fields(tmp_path):
    d = _paper_dict()
    d["hip_ref_convention"] = "sideways"
    with pytest.raises(ValueError, match="hip_ref_convention"):
        ControllerParams.load(_write(tmp_path, d))
    d = _paper_dict()
    d["extra"] = 1
    with pytest.raises(ValueError, match="extra"):
        ControllerParams.load(_write(tmp_path, d))
    d = _paper_dict()
    d["v_c"] = "fast"
    with pytest.raises(ValueError, match="v_c"):
        ControllerParams.load(_write(tmp_path, d))


def test_load_reports_the_path_of_a_malformed_file(tmp_path):
    f = tmp_path / "broken.json"
    f.write_text("{not json")
    with pytest.raises(ValueError, match="broken.json"):
        ControllerParams.load(f)


def test_tau_lead_is_off_by_default_and_travels_in_the_json_form(tmp_path):
    from coman_run_env.control.controller import CP_TAU_LEAD, CP_TAU_LEAD_ALPHA

    assert PAPER.tau_lead_gain == 0.0 and "tau_lead_gain" not in PAPER.to_dict()
    p = PAPER.with_options(tau_lead_gain=1.0, tau_lead_time=0.5)
    f = tmp_path / "x.json"
    p.save(f)
    q = ControllerParams.load(f)
    assert q == p and hash(q) == hash(p) and q.tau_lead_gain == 1.0 and q.tau_lead_time == 0.5
    assert q.with_options(tau_lead_gain=0.0, tau_lead_time=0.8) == PAPER
    cp = q.as_kernel_array()
    assert cp[CP_TAU_LEAD] == 1.0 and cp[CP_TAU_LEAD_ALPHA] == pytest.approx(1.0 - math.exp(-0.001 / 0.5))


@pytest.mark.parametrize("option, bad", [("tau_lead_gain", -0.1), ("tau_lead_gain", 5.1), ("tau_lead_gain", math.nan),
                                         ("tau_lead_time", 0.0), ("tau_lead_time", math.inf), ("tau_lead_time", "1")])
def test_tau_lead_options_are_checked(option, bad):
    with pytest.raises(ValueError, match=option):
        PAPER.with_options(**{option: bad})


def test_tau_feedback_is_off_by_default_and_travels_in_the_json_form(tmp_path):
    from coman_run_env.control.controller import CP_TAU_FB, CP_TAU_FB_BRAKE, CP_TAU_FB_CLIP

    assert PAPER.tau_feedback_gain == 0.0 and "tau_feedback_gain" not in PAPER.to_dict()
    assert PAPER.tau_feedback_clip == 0.2 and "tau_feedback_clip" not in PAPER.to_dict()
    assert PAPER.tau_feedback_brake_clip == 0.2 and "tau_feedback_brake_clip" not in PAPER.to_dict()
    p = PAPER.with_options(tau_feedback_gain=1.5, tau_feedback_clip=0.1, tau_feedback_brake_clip=0.0)
    f = tmp_path / "x.json"
    p.save(f)
    q = ControllerParams.load(f)
    assert q == p and hash(q) == hash(p) and q.tau_feedback_gain == 1.5 and q.tau_feedback_clip == 0.1
    assert q.tau_feedback_brake_clip == 0.0
    assert q != PAPER and q.with_options(tau_feedback_gain=0.0, tau_feedback_clip=0.2,
                                         tau_feedback_brake_clip=0.2) == PAPER
    cp = q.as_kernel_array()
    assert cp[CP_TAU_FB] == 1.5 and cp[CP_TAU_FB_CLIP] == 0.1 and cp[CP_TAU_FB_BRAKE] == 0.0


@pytest.mark.parametrize("option, bad", [("tau_feedback_gain", x) for x in (-0.1, 5.1, math.nan, math.inf, "1", True)]
                         + [("tau_feedback_clip", x) for x in (0.0, 1.1, math.nan, math.inf, "0.1")]
                         + [("tau_feedback_brake_clip", x) for x in (-0.01, 1.1, math.nan, "0")])
def test_tau_feedback_options_are_checked(option, bad):
    with pytest.raises(ValueError, match=option):
        PAPER.with_options(**{option: bad})


def test_speed_estimate_time_defaults_to_half_a_second_and_travels_in_the_json_form(tmp_path):
    from coman_run_env.control.controller import CP_VHAT_ALPHA
    from coman_run_env.params import SPEED

    assert PAPER.speed_estimate_time == SPEED.speed_estimate_tau == 0.5
    assert "speed_estimate_time" not in PAPER.to_dict()
    assert PAPER.as_kernel_array()[CP_VHAT_ALPHA] == 1e-3 / 0.5
    p = PAPER.with_options(speed_estimate_time=0.25)
    f = tmp_path / "x.json"
    p.save(f)
    q = ControllerParams.load(f)
    assert q == p and q.speed_estimate_time == 0.25 and q != PAPER
    assert q.with_options(speed_estimate_time=0.5) == PAPER
    assert q.as_kernel_array()[CP_VHAT_ALPHA] == pytest.approx(1e-3 / 0.25, rel=1e-15)


@pytest.mark.parametrize("bad", [0.0, 0.04, 5.1, -1.0, math.nan, math.inf, "0.5", True])
def test_speed_estimate_time_is_checked(bad):
    with pytest.raises(ValueError, match="speed_estimate_time"):
        PAPER.with_options(speed_estimate_time=bad)


def test_the_command_lead_is_off_by_default_and_travels_in_the_json_form(tmp_path):
    from coman_run_env.control.controller import CP_CMD_LEAD, CP_CMD_LEAD_N
    from coman_run_env.params import COMMAND_LEAD_WINDOW_DEFAULT
    from coman_run_env.task.speed_profiles import REFERENCE_SHAPING

    assert PAPER.command_lead_time == 0.0
    assert PAPER.command_lead_window == COMMAND_LEAD_WINDOW_DEFAULT == REFERENCE_SHAPING.slope_window
    assert PAPER.command_lead_gap == math.inf
    assert not {"command_lead_time", "command_lead_window", "command_lead_gap"} & set(PAPER.to_dict())
    p = PAPER.with_options(command_lead_time=0.4, command_lead_window=0.4, command_lead_gap=0.0)
    f = tmp_path / "x.json"
    p.save(f)
    q = ControllerParams.load(f)
    assert q == p and q != PAPER and (q.command_lead_time, q.command_lead_window, q.command_lead_gap) == (0.4, 0.4, 0.0)
    assert q.with_options(command_lead_time=0.0, command_lead_window=COMMAND_LEAD_WINDOW_DEFAULT,
                          command_lead_gap=math.inf) == PAPER
    cp = q.as_kernel_array()
    assert cp[CP_CMD_LEAD] == 0.4 and cp[CP_CMD_LEAD_N] == 400          # the window in whole 1 ms ticks


@pytest.mark.parametrize("option,bad", [("command_lead_time", x) for x in (-0.1, 5.1, math.nan, math.inf, "1")]
                         + [("command_lead_window", x) for x in (0.0, 2.1, math.nan, math.inf, True)]
                         + [("command_lead_gap", x) for x in (-0.01, 1.1, math.nan, -math.inf, "0")])
def test_command_lead_options_are_checked(option, bad):
    with pytest.raises(ValueError, match=option):
        PAPER.with_options(**{option: bad})
