"""Ground contact: the paper's penalty law with per-point stick/slip states (docs/model.md#feet).

Each foot has a 4×4 sole grid and a 3×4 toe grid of contact points. In the planar model (hip/ankle roll and yaw
welded at 0) the four points of one x-row (y ∈ {±0.015, ±0.045}) have identical positions in x–z, identical
velocities and hence identical states and forces, and their y-offsets cancel in the moments about x and z. So the law
is evaluated once per x-row and multiplied by ``points_per_row`` (= 4); ``tests/test_contact.py`` checks this
equivalence against a 16/12-point evaluation. Per point, with height z (ground z = 0) and velocity (ẋ, ż):

* normal (z ≤ 0): F_z = k_n·(−z)·max(0, 1 − d_n·ż)
* stiction: F_x = −k_t·Δx·max(0, 1 + d_t·sgn(Δx)·ẋ), Δx = x − x_anchor
* sliding: F_x = −μ_sl·F_z·sgn(ẋ) (no force when ẋ = 0)

States (per point, updated once per physics step at the step-start state; frozen within the step, e.g. over the RK4
stages): swing (z > 0) → sliding on first contact; sliding → stiction when |filtered ẋ| < 0.01 m/s (anchor = current x
unless within 1e-4 m of the previous anchor); stiction → sliding when |filtered tangential quantity| > μ_st·(filtered
F_z). The filters are first-order, τ = 0.01 s, backward Euler at the physics step; the velocity filter always tracks ẋ,
the force filters are driven to 0 in swing. The tangential quantity is the tangential force, except in stiction with
``stiction_quirk`` (default, [CODE] paper-era behaviour): there it is Δx·max(0, 1 + d_t·sgn(Δx)·ẋ) in metres (k_t
missing), so a stuck point practically releases only by lifting off. ``stiction_quirk=False`` uses k_t (physical).

Training ground (docs/model.md#training-ground, optimisation runs only, off by default): from t_start on, each foot's
points
meet a trapezoidal bump around the x of the other foot's last strike (right-foot points, world y < 0, use the left
foot's strike; left-foot points the right's), 2·half_width wide with ramps of ``ramp`` at both ends, its height growing
linearly to h_max at the end of the run. On a bump the law above is applied in the surface frame of the ground
profile at the point's x: penetration (z − h(x))·c and normal velocity (ż − h'·ẋ)·c along the tilted normal,
tangential velocity (ẋ + h'·ż)·c, c = 1/√(1 + h'²), and the two forces are rotated back to world x–z. The strike x is
the controller's strike event (docs/controller.md#gait-state-machine) with the striking foot's sole point under the
ankle
(layout.S_SOLE_X_*) [interpretation: the pack does not say which point of the foot]. The 4 points of one x-row share a
side, hence one bump, so the row reduction still holds.

The resultant force and moment (about the plate's sensor point: sole = foot frame (0, 0, −0.1), toe = toe hinge) of
each plate are clamped component-wise to ±5000 N / ±5000 N·m and applied as generalized forces through the analytic
planar Jacobian: a plate wrench (F_x, F_z, M_y) at point s adds F_x, F_z to the root slides and
(s_z − a_z)·F_x − (s_x − a_x)·F_z + M_y to every hinge of the chain (root pitch, hip, knee, ankle[, toe]) at a.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from coman_run_env.body import robot as R
from coman_run_env.compiled import inline_kernel, kernel


class ContactParams(NamedTuple):
    """Penalty contact constants (docs/model.md#contact-law; coman_model.json ``contact_model``)."""

    k_n: float = 8.15e4          # N/m, normal stiffness per point
    d_n: float = 30.0            # s/m, normal damping (Hunt–Crossley style factor)
    k_t: float = 8.2e3           # N/m, tangential stiction stiffness per point
    d_t: float = 30.0            # s/m
    mu_slide: float = 0.8        # sliding friction coefficient
    mu_static: float = 0.9       # break-away coefficient of the stiction → sliding test
    v_stick: float = 0.01        # m/s, sliding → stiction threshold on |filtered tangential velocity|
    anchor_tol: float = 1e-4     # m, keep the previous anchor when the new one is closer than this
    tau_filter: float = 0.01     # s, first-order low-pass time constant of the state filters
    force_clamp: float = 5000.0  # N, per-plate resultant force clamp (component-wise)
    moment_clamp: float = 5000.0  # N·m, per-plate resultant moment clamp (about the plate's sensor point)
    damping_cap: float = 0.0     # N·s/m per point, cap on the normal damping coefficient d_n·k_n·(−z); 0 = none
                                 # (paper). Not in the pack: only for the "soft" contact of the fast profile.


PAPER_CONTACT = ContactParams()


class TrainingGround(NamedTuple):
    """The original optimisation's growing ground bumps (docs/model.md#training-ground, [CODE, not in paper])."""

    t_start: float = 10.0        # s, flat ground before this
    h_max: float = 0.015         # m, bump height reached at the end of the run (t_final)
    half_width: float = 0.02     # m, the bump covers x_strike ± half_width
    ramp: float = 0.005          # m, rising and falling flank length (flat top between them)


TRAINING_GROUND = TrainingGround()


def bump_amplitude(t: float, t_final: float, ground: TrainingGround = TRAINING_GROUND) -> float:
    """Bump height at time t [s] of a run of horizon t_final [s]: 0 until t_start, then linear to h_max [m]."""
    if t <= ground.t_start or t_final <= ground.t_start:
        return 0.0
    return ground.h_max * min(1.0, (t - ground.t_start) / (t_final - ground.t_start))

# contact segment of pc (local offsets)
CP_KN = 0
CP_DN = 1
CP_KT = 2
CP_DT = 3
CP_MU_SL = 4
CP_MU_ST = 5
CP_V_STICK = 6
CP_ANCHOR_TOL = 7
CP_TAU_F = 8
CP_F_CLAMP = 9
CP_M_CLAMP = 10
CP_NPTS = 11        # points per row (4)
CP_QUIRK = 12       # 1.0: stiction quirk (paper-era code), 0.0: physical k_t variant
CP_ALPHA = 13       # filter gain dt/(τ + dt) of the backward-Euler low-pass at the physics step
CP_CMAX = 14        # normal damping cap [N·s/m per point], 0 = none
CP_TG_HALF = 15     # training-ground bump half width [m]
CP_TG_RAMP = 16     # its flank length [m]
N_CP = 17

# contact segment of ps (local offsets): 14 rows (right sole 0–3, right toe 4–6, left sole 7–10, left toe 11–13)
MODE_SWING = 0.0
MODE_SLIDE = 1.0
MODE_STICK = 2.0
CS_MODE = 0
CS_ANCHOR = 1
CS_FN_F = 2         # filtered normal force [N]
CS_T_F = 3          # filtered tangential quantity [N, or m in stiction with the quirk]
CS_V_F = 4          # filtered tangential velocity [m/s]
CS_STRIDE = 5
N_ROWS = 14
CS_PLATES = N_ROWS * CS_STRIDE     # 4 plates × (Fx, Fz, My): sole R, toe R, sole L, toe L
CS_GROUND = CS_PLATES + 12         # training ground: bump height now [m], last strike x right, left [m]
N_CS = CS_GROUND + 3
NO_STRIKE_X = -1e9
"""Last-strike x before any strike [m]: far behind, so no bump is met."""


def contact_pc(params: ContactParams = PAPER_CONTACT, *, dt: float, stiction_quirk: bool = True) -> np.ndarray:
    """The contact segment of ``pc`` (``CP_*`` offsets) for physics step ``dt`` [s]."""
    cp = np.zeros(N_CP)
    cp[CP_KN], cp[CP_DN], cp[CP_KT], cp[CP_DT] = params.k_n, params.d_n, params.k_t, params.d_t
    cp[CP_MU_SL], cp[CP_MU_ST], cp[CP_V_STICK] = params.mu_slide, params.mu_static, params.v_stick
    cp[CP_ANCHOR_TOL], cp[CP_TAU_F] = params.anchor_tol, params.tau_filter
    cp[CP_F_CLAMP], cp[CP_M_CLAMP] = params.force_clamp, params.moment_clamp
    cp[CP_NPTS] = float(R.GEOMETRY.points_per_row)
    cp[CP_QUIRK] = 1.0 if stiction_quirk else 0.0
    cp[CP_ALPHA] = lowpass_gain(dt, params.tau_filter)
    cp[CP_CMAX] = params.damping_cap
    cp[CP_TG_HALF] = TRAINING_GROUND.half_width
    cp[CP_TG_RAMP] = TRAINING_GROUND.ramp
    return cp


def reset_contact_state(cs: np.ndarray) -> None:
    """All points sliding (docs/model.md#contact-states initial state), anchors 0, filters 0, plate forces 0."""
    cs[:] = 0.0
    for r in range(N_ROWS):
        cs[r * CS_STRIDE + CS_MODE] = MODE_SLIDE
    cs[CS_GROUND + 1] = NO_STRIKE_X
    cs[CS_GROUND + 2] = NO_STRIKE_X


@kernel
def ground_update(cs: np.ndarray, height: float, strike_r: bool, strike_l: bool, x_r: float, x_l: float) -> None:
    """Training ground: set the bump height [m] and record a strike's x [m] (right, left)."""
    cs[CS_GROUND] = height
    if strike_r:
        cs[CS_GROUND + 1] = x_r
    if strike_l:
        cs[CS_GROUND + 2] = x_l


@inline_kernel
def bump_profile(x: float, x_s: float, amp: float, half: float, ramp: float) -> tuple[float, float]:
    """Height [m] and slope dh/dx [-] at x [m] of the trapezoidal bump centred on x_s: 0 outside x_s ± half,
    amp on the flat top, linear flanks of length ``ramp``."""
    u = x - (x_s - half)
    w = 2.0 * half
    if u <= 0.0 or u >= w:
        return 0.0, 0.0
    if u < ramp:
        return amp * u / ramp, amp / ramp
    if u > w - ramp:
        return amp * (w - u) / ramp, -amp / ramp
    return amp, 0.0


# ------------------------------------------------------------------------------------------------------------------
# Single-point laws (pure functions)
# ------------------------------------------------------------------------------------------------------------------
@inline_kernel
def sgn(v: float) -> float:
    """Sign of v (−1, 0 or +1)."""
    if v > 0.0:
        return 1.0
    if v < 0.0:
        return -1.0
    return 0.0


@inline_kernel
def normal_force(z: float, zd: float, k_n: float, d_n: float) -> float:
    """Normal force on one point [N], ≥ 0: k_n·(−z)·max(0, 1 − d_n·ż) for z ≤ 0, else 0."""
    if z > 0.0:
        return 0.0
    return k_n * (-z) * max(0.0, 1.0 - d_n * zd)


@inline_kernel
def capped_normal_force(z: float, zd: float, k_n: float, d_n: float, c_max: float) -> float:
    """Normal force with the damping coefficient capped [N], ≥ 0: max(0, k_n·(−z) − min(d_n·k_n·(−z), c_max)·ż).

    Equals :func:`normal_force` while d_n·k_n·(−z) ≤ c_max. Bounding the damping keeps an explicit step of Δt stable
    (c_max·Δt below the point's effective mass); used only by the fast profile's soft contact.
    """
    if z > 0.0:
        return 0.0
    spring = k_n * (-z)
    return max(0.0, spring - min(d_n * spring, c_max) * zd)


@inline_kernel
def stiction_force(dx: float, xd: float, k_t: float, d_t: float) -> float:
    """Stiction force along x on one point [N]: −k_t·Δx·max(0, 1 + d_t·sgn(Δx)·ẋ)."""
    return -k_t * dx * max(0.0, 1.0 + d_t * sgn(dx) * xd)


@inline_kernel
def sliding_force(fn: float, xd: float, mu: float) -> float:
    """Sliding friction along x on one point [N]: −μ·F_n·sgn(ẋ) (0 when ẋ = 0)."""
    return -mu * fn * sgn(xd)


def lowpass_gain(dt: float, tau: float) -> float:
    """Gain α = dt/(τ + dt) of one backward-Euler step of the first-order low-pass τ·ẏ = x − y."""
    return dt / (tau + dt)


@inline_kernel
def lowpass(y: float, x: float, alpha: float) -> float:
    """One backward-Euler low-pass step y + α·(x − y), α from :func:`lowpass_gain`."""
    return y + alpha * (x - y)


@inline_kernel
def clamp(v: float, lim: float) -> float:
    """v clipped to [−lim, lim]."""
    return min(max(v, -lim), lim)


@inline_kernel
def update_row_state(cs: np.ndarray, r: int, z: float, x: float, xd: float, fn: float, cp: np.ndarray) -> None:
    """One step of the per-point state machine and filters (module docstring) for row ``r``.

    ``fn`` = the point's normal force at this state [N]; the tangential quantity is computed here from the row's
    current (pre-transition) state.
    """
    o = r * CS_STRIDE
    alpha = cp[CP_ALPHA]
    cs[o + CS_V_F] = lowpass(cs[o + CS_V_F], xd, alpha)
    mode = cs[o + CS_MODE]
    if z > 0.0:
        fn_f = lowpass(cs[o + CS_FN_F], 0.0, alpha)
        t_f = lowpass(cs[o + CS_T_F], 0.0, alpha)
        # flush the decaying filters to 0 long before they turn subnormal (subnormal arithmetic is ~50× slower)
        cs[o + CS_FN_F] = fn_f if abs(fn_f) > 1e-100 else 0.0
        cs[o + CS_T_F] = t_f if abs(t_f) > 1e-100 else 0.0
        cs[o + CS_MODE] = MODE_SWING
        return
    if mode == MODE_STICK:
        dx = x - cs[o + CS_ANCHOR]
        if cp[CP_QUIRK] != 0.0:
            tq = -dx * max(0.0, 1.0 + cp[CP_DT] * sgn(dx) * xd)
        else:
            tq = stiction_force(dx, xd, cp[CP_KT], cp[CP_DT])
    elif mode == MODE_SLIDE:
        tq = sliding_force(fn, xd, cp[CP_MU_SL])
    else:
        tq = 0.0
    fn_f = lowpass(cs[o + CS_FN_F], fn, alpha)
    t_f = lowpass(cs[o + CS_T_F], tq, alpha)
    cs[o + CS_FN_F] = fn_f
    cs[o + CS_T_F] = t_f
    if mode == MODE_SWING:
        cs[o + CS_MODE] = MODE_SLIDE
    elif mode == MODE_SLIDE:
        if abs(cs[o + CS_V_F]) < cp[CP_V_STICK]:
            cs[o + CS_MODE] = MODE_STICK
            if abs(x - cs[o + CS_ANCHOR]) >= cp[CP_ANCHOR_TOL]:
                cs[o + CS_ANCHOR] = x
    else:
        if abs(t_f) > cp[CP_MU_ST] * fn_f:
            cs[o + CS_MODE] = MODE_SLIDE


@inline_kernel
def row_tangential(cs: np.ndarray, r: int, z: float, x: float, xd: float, fn: float, cp: np.ndarray) -> float:
    """Tangential force on one point of row ``r`` for its (frozen) state [N]; 0 in swing or above ground."""
    if z > 0.0:
        return 0.0
    o = r * CS_STRIDE
    mode = cs[o + CS_MODE]
    if mode == MODE_STICK:
        return stiction_force(x - cs[o + CS_ANCHOR], xd, cp[CP_KT], cp[CP_DT])
    if mode == MODE_SLIDE:
        return sliding_force(fn, xd, cp[CP_MU_SL])
    return 0.0


@inline_kernel
def row_surface(x: float, z: float, xd: float, zd: float, amp: float, x_s: float, half: float,
                ramp: float) -> tuple[float, float, float, float, float]:
    """A row's point in the ground's surface frame (module docstring, training ground): (penetration coordinate [m],
    normal velocity [m/s], tangential velocity [m/s], slope dh/dx [-], c = 1/√(1 + slope²)). Off a bump (``amp`` = 0
    or outside it) this is (z, ż, ẋ, 0, 1), the flat ground."""
    h = 0.0
    slope = 0.0
    if amp > 0.0:
        h, slope = bump_profile(x, x_s, amp, half, ramp)
    if h == 0.0 and slope == 0.0:
        return z, zd, xd, 0.0, 1.0
    c = 1.0 / np.sqrt(1.0 + slope * slope)
    return (z - h) * c, (zd - slope * xd) * c, (xd + slope * zd) * c, slope, c


@inline_kernel
def row_normal_force(zn: float, zdn: float, cp: np.ndarray) -> float:
    """Normal force on one point [N] at penetration coordinate ``zn`` and normal velocity ``zdn`` (the paper law, or
    the capped one when ``cp[CP_CMAX]`` > 0)."""
    if cp[CP_CMAX] <= 0.0:
        return normal_force(zn, zdn, cp[CP_KN], cp[CP_DN])
    return capped_normal_force(zn, zdn, cp[CP_KN], cp[CP_DN], cp[CP_CMAX])


@kernel
def leg_contact_states(cp: np.ndarray, cs: np.ndarray, kin: np.ndarray, side: int) -> None:
    """The contact state machine of one leg's 7 rows (filters, transitions, anchors: :func:`update_row_state`) at the
    state whose :func:`robot.leg_kinematics` is ``kin``; no force is applied. With the accepted-state arrangement the
    same update runs inside :func:`leg_contact` (``update=True``)."""
    amp = cs[CS_GROUND]
    x_s = cs[CS_GROUND + 2 - side]          # the other foot's last strike
    half, ramp = cp[CP_TG_HALF], cp[CP_TG_RAMP]
    for i in range(R.N_ROWS_LEG):
        k = R.K_ROWS + 4 * i
        x, z, xd, zd = kin[k], kin[k + 1], kin[k + 2], kin[k + 3]
        zn, zdn, xdt, _, _ = row_surface(x, z, xd, zd, amp, x_s, half, ramp)
        update_row_state(cs, side * R.N_ROWS_LEG + i, zn, x, xdt, row_normal_force(zn, zdn, cp), cp)


@kernel
def count_rows(cs: np.ndarray) -> tuple[float, float]:
    """(rows on the ground, rows in stiction) of the 14 rows' current modes."""
    on = 0.0
    stuck = 0.0
    for r in range(N_ROWS):
        mode = cs[r * CS_STRIDE + CS_MODE]
        if mode != MODE_SWING:
            on += 1.0
        if mode == MODE_STICK:
            stuck += 1.0
    return on, stuck


@kernel
def leg_contact(qfrc: np.ndarray, pi: np.ndarray, pc: np.ndarray, cp: np.ndarray, cs: np.ndarray,
                kin: np.ndarray, side: int, update: bool) -> None:
    """Contact of one leg: optional state update, row forces, plate clamp, generalized forces added to ``qfrc``.

    ``kin`` must hold :func:`robot.leg_kinematics` of this leg for the current state. Writes the clamped plate
    wrenches (Fx, Fz, My) into ``cs[CS_PLATES + 6·side : +6]`` (sole then toe).
    """
    npts = cp[CP_NPTS]
    fc, mc = cp[CP_F_CLAMP], cp[CP_M_CLAMP]
    wx = kin[R.K_WAIST]
    wz = kin[R.K_WAIST + 1]
    amp = cs[CS_GROUND]
    x_s = cs[CS_GROUND + 2 - side]          # the other foot's last strike
    half, ramp = cp[CP_TG_HALF], cp[CP_TG_RAMP]
    for plate in range(2):
        r0 = side * R.N_ROWS_LEG + (0 if plate == 0 else 4)
        nrow = 4 if plate == 0 else 3
        ks = R.K_SOLE if plate == 0 else R.K_TOE
        sx, sz = kin[ks], kin[ks + 1]
        fx_t = 0.0
        fz_t = 0.0
        my_t = 0.0
        for i in range(nrow):
            k = R.K_ROWS + 4 * ((0 if plate == 0 else 4) + i)
            x, z, xd, zd = kin[k], kin[k + 1], kin[k + 2], kin[k + 3]
            r = r0 + i
            zn, zdn, xdt, slope, c = row_surface(x, z, xd, zd, amp, x_s, half, ramp)
            fn = row_normal_force(zn, zdn, cp)
            if update:
                update_row_state(cs, r, zn, x, xdt, fn, cp)
            ft = row_tangential(cs, r, zn, x, xdt, fn, cp)
            if slope == 0.0:                    # flat ground or a bump's flat top: the law in world axes
                fx = ft
                fz = fn
            else:                               # on a flank: rotate the surface-frame forces back to world x-z
                fx = (ft - slope * fn) * c
                fz = (fn + slope * ft) * c
            fx_t += npts * fx
            fz_t += npts * fz
            my_t += npts * ((z - sz) * fx - (x - sx) * fz)
        fx_t = clamp(fx_t, fc)
        fz_t = clamp(fz_t, fc)
        my_t = clamp(my_t, mc)
        po = CS_PLATES + 6 * side + 3 * plate
        cs[po] = fx_t
        cs[po + 1] = fz_t
        cs[po + 2] = my_t
        if fx_t == 0.0 and fz_t == 0.0 and my_t == 0.0:
            continue
        # generalized forces (analytic planar Jacobian transpose)
        qfrc[pi[R.PI_X]] += fx_t
        qfrc[pi[R.PI_Z]] += fz_t
        t_w = (sz - wz) * fx_t - (sx - wx) * fz_t + my_t
        qfrc[pi[R.PI_PITCH]] += t_w
        j = R.PI_J0 + 3 * side
        qfrc[pi[j]] += t_w
        qfrc[pi[j + 1]] += (sz - kin[R.K_KNEE + 1]) * fx_t - (sx - kin[R.K_KNEE]) * fz_t + my_t
        qfrc[pi[j + 2]] += (sz - kin[R.K_ANKLE + 1]) * fx_t - (sx - kin[R.K_ANKLE]) * fz_t + my_t
        if plate == 1:
            qfrc[pi[R.PI_TOE_R + side]] += my_t    # toe hinge = toe sensor point
