"""ControllerParams: table, bounds, speed laws, [0, 1] mapping, JSON I/O and its validation errors."""

from __future__ import annotations

import json
import math
import re
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coman_run_env import assets_dir
from coman_run_env import layout as L
from coman_run_env.fidelity import DEFAULT_PHYSICS_STEP
from coman_run_env.params import (
    GROUPS,
    PAPER_MIN_STANCE,
    SPECS,
    CommandLead,
    ControllerParams,
    LeadLimit,
    TauFeedback,
    effective_hip_ref,
    effective_hip_ref_to_stored,
    shipped_sets,
    stored_hip_ref_to_effective,
)

PAPER = ControllerParams.paper()

# docs/parameter_sets.md#reduced-optimisation-bounds, PAPER set (v_c = 1.5): tabulated effective values, printed to 5
# significant digits.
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
    assert "OptiResults.cc" in PAPER.provenance["made"]["how"]            # the original results file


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


def test_the_paper_set_has_no_reference_stages_and_the_papers_minimum_stance():
    assert PAPER.reference == () and PAPER.to_dict()["reference"] == []
    assert PAPER.min_stance == PAPER_MIN_STANCE == 0.2 and "min_stance" not in PAPER.to_dict()


def test_min_stance_defaults_to_the_papers_and_is_written_only_when_changed(tmp_path):
    p = PAPER.with_options(min_stance=0.18)
    f = tmp_path / "x.json"
    p.save(f)
    q = ControllerParams.load(f)
    assert q.min_stance == 0.18 and q.to_dict()["min_stance"] == 0.18
    assert q == p and q != PAPER and hash(q) == hash(p)
    assert q.replace(K_HAM=4.0).min_stance == 0.18                        # replace() keeps it
    assert q.with_options(min_stance=0.2) == PAPER.with_options(provenance=q.provenance)


@pytest.mark.parametrize("bad", [0.0, 0.04, 0.51, -0.2, math.nan, math.inf, "0.2", True])
def test_min_stance_must_be_a_duration_in_its_range(bad, tmp_path):
    with pytest.raises(ValueError, match="min_stance"):
        PAPER.with_options(min_stance=bad)
    d = _paper_dict()
    d["min_stance"] = bad
    with pytest.raises(ValueError, match="min_stance"):
        ControllerParams.load(_write(tmp_path, d))


def test_with_options_rejects_an_unknown_option():
    with pytest.raises(TypeError, match="v_ref_max"):
        PAPER.with_options(v_ref_max=1.6)


SHIPPED = ["fast", "initial_1p5", "paper", "tracking", "tracking_cma", "tracking_paper_method", "tracking_pso"]


def test_the_shipped_sets_are_exactly_the_seven_of_the_readme():
    assert shipped_sets() == ("fast", "initial_1p5", "paper", "tracking", "tracking_cma", "tracking_paper_method",
                              "tracking_pso")


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_set_loads_by_name_and_round_trips_its_file(name, tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = ControllerParams.load(name)
    assert p == ControllerParams.load(assets_dir() / "params" / f"{name}.json")
    assert json.loads((assets_dir() / "params" / f"{name}.json").read_text(encoding="utf-8")) == p.to_dict()
    assert p.physics_step in (125e-6, 62.5e-6, 1e-3)


def test_loading_by_name_works_from_any_working_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert ControllerParams.load("tracking").reference == ControllerParams.load(
        assets_dir() / "params" / "tracking.json").reference


def test_loading_an_unknown_set_name_lists_the_shipped_sets():
    with pytest.raises(ValueError, match="no shipped parameter set 'trackin'.*tracking_cma"):
        ControllerParams.load("trackin")


def test_the_tracking_set_leads_the_command_and_feeds_the_body_speed_back_on_tau():
    p = ControllerParams.load("tracking")
    assert p.reference == (CommandLead(time=0.4, window=0.4, gap=0.0), TauFeedback(gain=1.75, clip=0.2,
                                                                                   brake_clip=0.2))
    assert p.fidelity == "paper" and p.physics_step == 62.5e-6 and p.min_stance == 0.2


def test_the_single_speed_sets_are_the_paper_controller_with_other_values():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sets = {n: ControllerParams.load(n) for n in ("initial_1p5", "fast")}
    for name, p in sets.items():
        assert p.reference == () and p.min_stance == 0.2 and p.v_c == PAPER.v_c, name
        assert p.values() != PAPER.values(), name
    assert sets["fast"].fidelity == "fast" and sets["fast"].physics_step == 1e-3
    assert sets["initial_1p5"].fidelity == "paper" and sets["initial_1p5"].physics_step == 125e-6


def test_the_matched_pair_bounds_the_lead_and_speeds_a_slow_body_up_at_the_62_5_us_step():
    pair = {n: ControllerParams.load(n) for n in ("tracking_cma", "tracking_pso")}
    for name, p in pair.items():
        assert p.reference == (LeadLimit(max_lead=0.05), TauFeedback(gain=1.0, clip=0.1, brake_clip=0.0)), name
        assert p.fidelity == "paper" and p.physics_step == 62.5e-6 and p.min_stance == 0.2, name
    assert pair["tracking_cma"].values() != pair["tracking_pso"].values()
    made = {n: p.provenance["made"] for n, p in pair.items()}
    assert made["tracking_pso"]["budget_sim_seconds"] == math.floor(made["tracking_cma"]["budget_sim_seconds"])
    assert made["tracking_pso"]["used_sim_seconds"] >= made["tracking_pso"]["budget_sim_seconds"]
    assert made["tracking_cma"]["start"] == made["tracking_pso"]["start"]
    assert made["tracking_cma"]["pair"] == made["tracking_pso"]["pair"]


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_set_says_how_it_was_made_and_what_it_measured(name):
    text = (assets_dir() / "params" / f"{name}.json").read_text(encoding="utf-8")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = ControllerParams.load(name)
    made, headline = p.provenance["made"], p.provenance["headline"]
    assert made["commit"] and made["date"].startswith("20"), name
    if name != "paper":                                           # transcribed: there is no run to repeat
        assert "python -m train.optimize" in made["command"] and made["budget_sim_seconds"] > 0, name
        assert made["fidelity"] == p.fidelity and made["physics_step"] == p.physics_step, name
    commands = headline.get("commands", [headline.get("command")])
    assert commands and all(c.startswith("python -m eval.") for c in commands), name
    assert headline["commit"] and headline["results"], name
    assert "no longer shipped" in made.get("start", "") or "(shipped)" in made.get("start", "(shipped)")
    for start in re.findall(r"--params (\S+)", made.get("command", "")):
        assert start.startswith("/tmp/") or start in shipped_sets(), (name, start)
    assert not re.search(r"session [0-9]|sessions? [0-9]+|issue [0-9]+|eval/results/s[0-9]", text, re.I), name


@pytest.mark.parametrize("name", SHIPPED)
def test_loading_a_shipped_set_warns_exactly_when_its_physics_step_is_not_its_fidelitys_default(name):
    from coman_run_env.params import parameter_set

    path = assets_dir() / "params" / f"{name}.json"
    parameter_set._WARNED_STEPS.clear()
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        p = ControllerParams.load(name)
        ControllerParams.load(path)
    steps = [str(w.message) for w in rec if "physics step" in str(w.message)]
    assert len(steps) == (0 if p.physics_step == DEFAULT_PHYSICS_STEP[p.fidelity] else 1), (name, steps)
    assert name != "initial_1p5" or "125 µs" in steps[0]


def test_the_matched_pair_made_under_another_step_would_warn_once(tmp_path):
    d = json.loads((assets_dir() / "params" / "tracking_pso.json").read_text(encoding="utf-8"))
    d["physics_step"] = 125e-6
    f = _write(tmp_path, d)
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        ControllerParams.load(f)
        ControllerParams.load(f)
    assert [str(w.message) for w in rec if "physics step" in str(w.message)] == [
        "p.json records a 125 µs physics step; the 'paper' default is 62.5 µs (the physics argument timestep sets "
        "the step)"]


def test_loading_a_set_made_under_another_physics_step_warns_once(tmp_path):
    d = _paper_dict()
    d["physics_step"] = 125e-6
    f = _write(tmp_path, d)
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        ControllerParams.load(f)
        ControllerParams.load(f)
    msgs = [str(w.message) for w in rec if "physics step" in str(w.message)]
    assert len(msgs) == 1 and "125 µs" in msgs[0] and "62.5 µs" in msgs[0]
    d["physics_step"] = 62.5e-6
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ControllerParams.load(_write(tmp_path, d))


@pytest.mark.parametrize("bad", [0.0, -1e-4, math.inf, "1e-4", True])
def test_physics_step_must_be_a_positive_duration_or_null(bad, tmp_path):
    d = _paper_dict()
    d["physics_step"] = bad
    with pytest.raises(ValueError, match="physics_step"):
        ControllerParams.load(_write(tmp_path, d))


def test_a_file_of_the_old_flat_option_format_is_rejected_with_its_version(tmp_path):
    d = _paper_dict()
    d["format_version"] = 1
    with pytest.raises(ValueError, match="format_version"):
        ControllerParams.load(_write(tmp_path, d))
    d = _paper_dict()
    d["tau_feedback_gain"] = 1.0
    with pytest.raises(ValueError, match="tau_feedback_gain"):
        ControllerParams.load(_write(tmp_path, d))


def _write(tmp_path, d):
    f = tmp_path / "p.json"
    f.write_text(json.dumps(d))
    return f


def _paper_dict():
    """The paper set's JSON form, recorded under the default physics step (so that loading it does not warn)."""
    return {**PAPER.to_dict(), "physics_step": DEFAULT_PHYSICS_STEP["paper"]}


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


def test_a_reference_pipeline_round_trips_in_the_json_form_and_is_part_of_equality(tmp_path):
    stages = [{"stage": "command_lead", "time": 0.5, "window": 0.3}, {"stage": "tau_feedback", "gain": 1.0,
                                                                     "brake_clip": 0.0}]
    p = PAPER.with_options(reference=stages)
    assert p.reference == (CommandLead(time=0.5, window=0.3, gap=None), TauFeedback(gain=1.0, clip=0.2,
                                                                                    brake_clip=0.0))
    f = tmp_path / "x.json"
    p.save(f)
    assert json.loads(f.read_text())["reference"] == [
        {"stage": "command_lead", "time": 0.5, "window": 0.3, "gap": None},
        {"stage": "tau_feedback", "gain": 1.0, "clip": 0.2, "brake_clip": 0.0}]
    q = ControllerParams.load(f)
    assert q == p and hash(q) == hash(p) and q != PAPER
    assert q.replace(K_HAM=4.0).reference == p.reference                 # replace() keeps it
    assert q.with_options(reference=()).reference == ()


@pytest.mark.parametrize("stage, match", [
    ({"stage": "command_lead", "time": 0.0}, "time"),
    ({"stage": "command_lead", "time": 5.1}, "time"),
    ({"stage": "command_lead", "time": math.nan}, "time"),
    ({"stage": "command_lead", "time": 0.4, "window": 0.0}, "window"),
    ({"stage": "command_lead", "time": 0.4, "window": 2.1}, "window"),
    ({"stage": "command_lead", "time": 0.4, "gap": -0.1}, "gap"),
    ({"stage": "command_lead", "time": 0.4, "gap": math.inf}, "gap"),
    ({"stage": "command_lead", "time": "0.4"}, "time"),
    ({"stage": "command_lead"}, "time"),
    ({"stage": "command_lead", "time": 0.4, "lag": 1.0}, "lag"),
    ({"stage": "tau_feedback", "gain": 0.0}, "gain"),
    ({"stage": "tau_feedback", "gain": 5.1}, "gain"),
    ({"stage": "tau_feedback", "gain": True}, "gain"),
    ({"stage": "tau_feedback", "gain": 1.0, "clip": 0.0}, "clip"),
    ({"stage": "tau_feedback", "gain": 1.0, "brake_clip": 1.1}, "brake_clip"),
    ({"stage": "speed_limit", "v_max": 1.6}, "speed_limit"),
    ({"time": 0.4}, "stage"),
])
def test_a_bad_reference_stage_is_rejected_naming_its_field(stage, match, tmp_path):
    with pytest.raises(ValueError, match=match):
        PAPER.with_options(reference=[stage])
    d = _paper_dict()
    d["reference"] = [stage]
    with pytest.raises(ValueError, match=match):
        ControllerParams.load(_write(tmp_path, d))


def test_reference_stages_must_come_before_tau_stages():
    with pytest.raises(ValueError, match="before"):
        PAPER.with_options(reference=[TauFeedback(gain=1.0), CommandLead(time=0.4)])
    with pytest.raises(ValueError, match="list"):
        PAPER.with_options(reference={"stage": "command_lead", "time": 0.4})


def test_a_shipped_set_loads_by_name_from_an_installed_package_layout(tmp_path):
    """The wheel force-includes ``assets`` as ``coman_run_env/assets``: a copy of the package laid out that way, run
    from an unrelated directory, loads ``"tracking"`` by name."""
    import shutil
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    site = tmp_path / "site"
    shutil.copytree(root / "coman_run_env", site / "coman_run_env", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(root / "assets" / "params", site / "coman_run_env" / "assets" / "params")
    work = tmp_path / "elsewhere"
    work.mkdir()
    code = ("from coman_run_env import assets_dir; from coman_run_env.params import ControllerParams; "
            "p = ControllerParams.load('tracking'); print(assets_dir(), [s.STAGE for s in p.reference])")
    out = subprocess.run([sys.executable, "-c", code], cwd=work, env={"PYTHONPATH": str(site), "PATH": ""},
                         capture_output=True, text=True, timeout=120, check=True).stdout
    assert str(site / "coman_run_env" / "assets") in out and "['command_lead', 'tau_feedback']" in out
