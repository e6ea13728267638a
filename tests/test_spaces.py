"""Search spaces: [0, 1]^n <-> ControllerParams maps, their contents and bounds."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from baselines.optim.spaces import (
    INITIAL_EXCLUDED,
    MULTI_SPEED_SPACES,
    REDUCED_BOUNDS,
    ROBUST_REFLEXES,
    SPACES,
    make_space,
    reduced_bound_conflicts,
    reduced_zero_conflicts,
)
from coman_run_env.layout import INIT_FIELDS, SPEED_LAW_NAMES
from coman_run_env.params import PAPER_ERA_SEARCH_BOUNDS, SPEED_LAWS, ControllerParams


@pytest.fixture(scope="module")
def spaces():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return {name: make_space(name, speed=None if name in MULTI_SPEED_SPACES else 1.35) for name in SPACES}


def unit_vectors(dim: int):
    return arrays(np.float64, dim, elements=st.floats(0.0, 1.0, allow_nan=False))


@pytest.mark.parametrize("name", SPACES)
def test_unit_vector_round_trips_through_params(spaces, name):
    space = spaces[name]

    @settings(max_examples=40, deadline=None)
    @given(unit_vectors(space.dim))
    def check(x):
        back = space.to_unit(space.to_params(x), clip=False)
        np.testing.assert_allclose(back, x, rtol=0, atol=1e-9)

    check()


@pytest.mark.parametrize("name", SPACES)
def test_unit_corners_map_to_the_coordinate_bounds(spaces, name):
    space = spaces[name]
    np.testing.assert_allclose(space.physical_of(space.to_params(np.zeros(space.dim))), space.lower, atol=1e-12)
    np.testing.assert_allclose(space.physical_of(space.to_params(np.ones(space.dim))), space.upper, atol=1e-12)


@pytest.mark.parametrize("name", ["initial", "tracking", "full"])
def test_paper_spaces_use_controller_params_bounds_or_the_paper_era_ones(spaces, name):
    space = spaces[name]
    base = space.base
    for c in space.coords:
        assert (c.lower, c.upper) == PAPER_ERA_SEARCH_BOUNDS.get(c.param, base.bounds(c.param))
        assert c.param == c.name
    if name != "tracking":
        assert space.coords[space.names.index("d_sp")].upper == 0.1       # the paper-era code bound


def test_robust_space_adds_the_stance_preparation_reflexes_with_their_widened_bounds(spaces):
    space, tracking = spaces["robust"], spaces["tracking"]
    assert space.names == tracking.names + ROBUST_REFLEXES and space.dim == 29
    assert space.multi_speed and space.speed is None
    for c in space.coords:
        assert (c.lower, c.upper) == space.base.bounds(c.param)
    assert space.base.bounds("d_sp") == (-0.3, 0.3)
    p = space.to_params(np.ones(space.dim))
    assert p["d_sp"] == pytest.approx(0.3, abs=1e-12)
    with pytest.raises(ValueError, match="list of speeds"):
        make_space("robust", speed=1.5)


def test_tracking_space_holds_the_20_speed_law_coefficients_and_3_constants(spaces):
    space = spaces["tracking"]
    laws = [n for law in SPEED_LAWS for n in (law.K, law.L, law.M) if n is not None]
    assert space.dim == 23
    assert set(space.names) == set(laws) | {"theta_ref", "phi_h_ref", "k_phi_k"}
    assert space.multi_speed and space.speed is None


def test_full_space_is_the_initial_coordinates_scored_over_several_speeds(spaces):
    full, initial = spaces["full"], spaces["initial"]
    assert full.names == initial.names
    assert full.multi_speed and full.speed is None
    with pytest.raises(ValueError, match="list of speeds"):
        make_space("full", speed=1.5)


def test_initial_space_holds_optimised_parameters_and_table_i_state_only(spaces):
    space = spaces["initial"]
    base = space.base
    names = set(space.names)
    assert not names & set(INITIAL_EXCLUDED)
    assert not names & set(base.names("dead"))
    assert names >= set(base.names("speed_law")) | set(base.names("reflex")) | {"theta_ref", "phi_h_ref", "k_phi_k"}
    assert names >= set(INIT_FIELDS) - {"vx_w"}
    assert {"gamma_a", "gamma_b", "gamma_c", "eta_a", "eta_b", "eta_c", "eta_d", "eta_e"} <= names
    assert space.speed == 1.35 and not space.multi_speed


@pytest.mark.parametrize("name", SPACES)
def test_parameters_outside_the_space_keep_their_base_values(spaces, name):
    space = spaces[name]
    p = space.to_params(np.full(space.dim, 0.3))
    set_by_space = {c.param for c in space.coords} | set(space.zero_terms)
    for n in space.base.names():
        if n not in set_by_space:
            assert p[n] == space.base[n], n


def test_reduced_space_makes_each_speed_law_constant_at_the_searched_value(spaces):
    space = spaces["reduced"]
    x = np.linspace(0.1, 0.9, space.dim)
    p = space.to_params(x)
    phys = dict(zip(space.names, space.to_physical(x), strict=True))
    for n_strikes in (0, 6):  # before the 6th strike only K acts; after it the law is evaluated at v_ref
        laws = dict(zip(SPEED_LAW_NAMES, p.speed_laws(space.speed, n_strikes=n_strikes), strict=True))
        for name in SPEED_LAW_NAMES:
            assert laws[name] == pytest.approx(phys[name], rel=0, abs=1e-12), (name, n_strikes)
    for name in ("theta_ref", "phi_h_ref", "k_phi_k"):
        assert p[name] == pytest.approx(phys[name], abs=1e-12)


def test_reduced_space_bounds_are_the_pack_bounds_within_controller_params_bounds(spaces):
    space = spaces["reduced"]
    pack = {b.name: (b.lower, b.upper) for b in REDUCED_BOUNDS}
    assert space.names == tuple(b.name for b in REDUCED_BOUNDS)
    conflicts = {c.coordinate for c in reduced_bound_conflicts(space.base)}
    for c in space.coords:
        lo, hi = space.base.bounds(c.param)
        assert c.lower == max(pack[c.name][0], lo) and c.upper == min(pack[c.name][1], hi)
        assert (c.lower, c.upper) != pack[c.name] or c.name not in conflicts


def test_reduced_space_warns_when_pack_bounds_exceed_controller_params_bounds():
    if not reduced_bound_conflicts():
        pytest.skip("ControllerParams bounds admit every docs/parameter_sets.md#reduced-optimisation-bounds bound")
    with pytest.warns(UserWarning, match="intersection"):
        make_space("reduced")


def test_reduced_space_zeroes_l_and_m_terms_or_recentres_the_laws(spaces):
    space = spaces["reduced"]
    p = space.to_params(np.full(space.dim, 0.5))
    if reduced_zero_conflicts(space.base):
        assert space.v_c_override == space.speed and p.v_c == space.speed and not space.zero_terms
    else:
        assert space.v_c_override is None and p.v_c == space.base.v_c
        for term in space.zero_terms:
            assert p[term] == 0.0


@pytest.mark.parametrize("bad", [np.full(11, 1.1), np.full(11, -0.01), np.full(11, np.nan), np.full(10, 0.5)])
def test_unit_vectors_outside_the_cube_or_of_wrong_length_are_refused(spaces, bad):
    with pytest.raises(ValueError):
        spaces["reduced"].to_params(bad)


def test_warm_start_outside_the_space_is_clipped_with_a_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        space = make_space("reduced", speed=1.7)  # the paper set's k_HFL2(1.7) = 16.9 > 12
    with pytest.warns(UserWarning, match="k_HFL2"):
        x = space.to_unit(ControllerParams.paper())
    assert x[space.names.index("k_HFL2")] == 1.0
    assert np.all((x >= 0) & (x <= 1))


def test_produced_sets_carry_the_run_fidelity():
    space = make_space("tracking", fidelity="fast")
    assert space.to_params(np.full(space.dim, 0.5)).fidelity == "fast"


def test_unknown_space_and_misused_speed_are_errors():
    with pytest.raises(ValueError, match="unknown search space"):
        make_space("everything")
    with pytest.raises(ValueError, match="list of speeds"):
        make_space("tracking", speed=1.5)
    with pytest.raises(ValueError, match="positive"):
        make_space("initial", speed=-1.0)


# --- natural CMA-ES steps -----------------------------------------------------------------------------------------
def test_natural_steps_give_each_coordinate_the_same_relative_step():
    base = ControllerParams.load("tracking")
    space = make_space("tracking", base=base)
    steps = dict(zip(space.names, space.natural_steps() * (space.upper - space.lower), strict=True))
    assert steps["theta_ref"] == pytest.approx(abs(base["theta_ref"]))
    assert steps["K_HFL1"] == pytest.approx(abs(base["K_HFL1"]))
    # a law's L and M terms move it as much as its K term does at 0.25 m/s from v_c
    assert steps["L_tau"] * 0.25 == pytest.approx(abs(base["K_tau"]))
    assert steps["M_tau"] * 0.25**2 == pytest.approx(abs(base["K_tau"]))
    assert steps["L_HFL1"] * 0.25 == pytest.approx(abs(base["K_HFL1"]))


def test_natural_steps_have_a_floor_for_values_at_zero():
    base = ControllerParams.paper()
    space = make_space("tracking", base=base.replace(theta_ref=0.0))
    i = space.names.index("theta_ref")
    assert space.natural_steps()[i] == pytest.approx(1e-3)
    assert np.all(space.natural_steps() > 0)


def test_natural_steps_of_the_reduced_space_use_the_law_values_themselves(spaces):
    space = spaces["reduced"]
    assert np.all(np.isfinite(space.natural_steps())) and np.all(space.natural_steps() > 0)
