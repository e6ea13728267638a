"""The physics kernel: one compiled 1 ms controller period of COMAN (contact, actuators, integration, stop checks).

``physics_tick`` is the contract with the simulation loop (which calls it from its own compiled loop)::

    status = physics_tick(pc, ps, pi, qpos, qvel, qacc, qfrc_applied, tau_ref, noise, do_pi, sensors)

* ``pc`` float64 constants, ``ps`` float64 mutable state, ``pi`` int64 configuration (C function and
  mjModel/mjData addresses, indices, modes; layouts in :mod:`coman_run_env.body.arrays`); ``qpos``..``qfrc_applied``
  are the MjData arrays (views).
* ``tau_ref`` float64[10] torque references [N·m] (layout.JOINT_NAMES order), ``noise`` float64[16] torque-sensor
  noise now [N·m] (one per actuator), ``do_pi`` runs the PI update at the start of the tick (False only for the first
  tick of a run: the original's controller first runs at t = 1 ms, u = 0 before).
* Per physics step: the contact state machine, contact forces and actuator torques into ``qfrc_applied``, one
  integration step (:mod:`coman_run_env.body.integrators`), motor ODE, stop checks (docs/model.md#stop-conditions).
* The state these see (``contact_state``, docs/model.md#the-originals-order-of-work-inside-one-step): ``"last_stage"``
  (RK4 only) = the original's order: the contact state machine, the stop checks, the sensors handed to the controller
  and the PI loop run on the last RK4 stage state of the previous step (y_{n−1} + Δt·k₃, the stage-4 evaluation
  point; y_0 after a reset); ``"accepted"`` = all of them on the accepted state y_n. The plate forces in the sensors
  are in both cases those of the step's last force evaluation (stage 4 for RK4).
* Returns a ``layout.ST_*`` code; stops integrating at the first failure. On ``ST_UNSTABLE`` the state before the
  failed step is restored (entries that were already non-finite are set to 0), so ``sensors`` (refreshed at the end
  of the tick) never hold NaN. After a tick, mjData's derived quantities (xpos, cam_xpos, ...) are stale: call
  ``mujoco.mj_forward`` before rendering.

Integrators: ``"rk4_frozen"`` (the paper default) and full ``"rk4"`` (its accuracy reference), see
:mod:`~coman_run_env.body.integrators`; ``"implicitfast"`` = MuJoCo's implicitfast through ``mj_step`` (the fast
profile). The forward evaluation is ``mjcapi.LEAN_FORWARD`` (the ``mj_forward`` stages that matter without MuJoCo
contacts), or ``mj_forward`` for ``contact="mujoco"``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import mujoco
import numpy as np
from numba import njit

from coman_run_env import layout as L
from coman_run_env.body import actuators as A
from coman_run_env.body import arrays as K
from coman_run_env.body import contact as C
from coman_run_env.body import integrators as I
from coman_run_env.body import mjcapi
from coman_run_env.body import robot as R
from coman_run_env.compiled import kernel
from coman_run_env.fidelity import DEFAULT_PHYSICS_STEP, FIDELITIES
from coman_run_env.validation import as_float

# the kernel arrays' blocks and their offsets, also readable here (physics.PS_CONTACT, physics.STATE, ...)
INDICES, CONSTANTS, STATE, RK4_SCRATCH, FROZEN, LAST_STAGE = (K.INDICES, K.CONSTANTS, K.STATE, K.RK4_SCRATCH,
                                                              K.FROZEN, K.LAST_STAGE)
for _block, _prefix, _size in ((INDICES, "PI_", "N_PI"), (CONSTANTS, "PC_", "N_PC"), (STATE, "PS_", "N_PS"),
                               (RK4_SCRATCH, "RK_", "N_RK"), (FROZEN, "FRZ_", "N_FRZ"), (LAST_STAGE, "LS_", "N_LS")):
    _block.export(globals(), _prefix, _size)

# ---------------------------------------------------------------------------------------------- options and profiles
CONTACTS = ("paper", "soft", "mujoco", "none")
ACTUATORS = ("sea", "ideal")
INTEGRATORS = ("implicitfast", "rk4", "rk4_frozen")
CONTACT_STATES = ("accepted", "last_stage")
"""Where the contact state machine, sensors, PI loop and stop checks look (module docstring)."""

SOFT_CONTACT = C.ContactParams(k_n=C.PAPER_CONTACT.k_n / 8.0, k_t=C.PAPER_CONTACT.k_t / 8.0, damping_cap=60.0)
"""[DERIVED, not in the pack] ``contact="soft"`` (fast profile): the paper law with k_n, k_t / 8 and the normal damping
coefficient d_n·k_n·(−z) capped at 60 N·s/m per point, so that an explicit 1 ms step stays stable (the uncapped law
at 1 ms explodes at the first landing for any k from /4 to ×1). Chosen on the paper's controller parameters at 1 ms
(SEA, implicitfast): running for ≥ 3 s on seeds 0 and 1 with one lift-off per step; k /4 with cap 60 or k /8 with
cap 120 fell within 2.7 s, k /4 cap 120 needs 0.5 ms. Standing penetration ≈ 0.9 mm."""

PROFILES: dict[str, dict[str, Any]] = {
    "paper": {"contact": "paper", "actuators": "sea", "integrator": "rk4_frozen",
              "timestep": DEFAULT_PHYSICS_STEP["paper"], "contact_state": "accepted",
              "inertia_refresh_interval": 5e-4},
    "fast": {"contact": "soft", "actuators": "sea", "integrator": "implicitfast",
             "timestep": DEFAULT_PHYSICS_STEP["fast"], "contact_state": "accepted"},
}
"""Defaults per fidelity (docs/model.md#fidelity-profiles); explicit kwargs override.

paper: RK4 stages with the mass matrix and the bias forces (gravity, Coriolis) refreshed every 0.5 ms
(``inertia_refresh_interval``) instead of at every stage (``"rk4_frozen"``); the contact, SEA and joint spring forces,
which carry the fast dynamics, are evaluated at every stage as in full RK4. The step and the contact-state
arrangement are chosen by the fall statistics of the paper's parameter set against the original's
(docs/model.md#integration-and-the-physics-step, docs/results.md#physics-step-study; ``python -m eval.fidelity``).

fast: one step per tick. MuJoCo's implicit joint damping is needed at 1 ms (explicit joint damping lets the free toe
diverge within a few ms). SEA actuators are kept: they cost little, and with ideal torque the paper's first-tick
muscle transient (hip τ_ref ≈ 120 N·m at t = 1 ms) throws a joint out of its stop range within 12 ms."""

CONTROLLER_PERIOD = A.SEA_COMMON.controller_period
WELD_HELD_ABOVE_DT = 2.5e-4
"""[DERIVED] Physics steps above this [s] weld the held joints by default: the shoulder-yaw SEA (K_s = 8400 N·m/rad on
≈ 1e-3 kg·m² of arm yaw inertia, ω ≈ 3e3 rad/s) is unstable for the explicit motor/joint step at 1 ms."""


def check_timestep(timestep: Any) -> float:
    """``timestep`` as a float [s]; ValueError unless it is > 0 and divides the 1 ms controller period."""
    dt = as_float("timestep", timestep, "a number of seconds")
    nsub = round(CONTROLLER_PERIOD / dt) if dt > 0 and math.isfinite(dt) else 0
    if nsub < 1 or abs(nsub * dt - CONTROLLER_PERIOD) > 1e-12:
        raise ValueError(f"timestep must divide the 1 ms controller period, got {timestep!r}")
    return dt


def timestep_argument(text: str) -> float:
    """argparse type of the command lines' ``--timestep``: :func:`check_timestep` with argparse's error type."""
    import argparse

    try:
        return check_timestep(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


# ---------------------------------------------------------------------------------------------- compiled kernel
@njit(cache=True, _nrt=True)    # MuJoCo's sensor view needs NRT (coman_run_env.compiled)
def _mujoco_plates(ps: np.ndarray, pi: np.ndarray) -> None:
    """contact="mujoco": plate normal forces from the 4 touch sensors (Fx, My not measured: 0)."""
    n = pi[K.PI_NSENSOR]
    if n < 4:
        return
    sd = mjcapi.f64_view(pi[K.PI_SENSOR_ADDR], n)
    for p in range(4):
        o = K.PS_CONTACT + C.CS_PLATES + 3 * p
        ps[o] = 0.0
        ps[o + 1] = sd[p]
        ps[o + 2] = 0.0


@kernel
def _one_step(pc: np.ndarray, ps: np.ndarray, pi: np.ndarray, qpos: np.ndarray, qvel: np.ndarray, qacc: np.ndarray,
              qfrc: np.ndarray) -> bool:
    """One physics step with the configured integrator; False when it went non-finite."""
    if pi[K.PI_INTEG] == K.INTEG_RK4 or pi[K.PI_INTEG] == K.INTEG_RK4_FROZEN:
        return I.step_rk4(pc, ps, pi, qpos, qvel, qacc, qfrc)
    ok = I.step_mj(pc, ps, pi, qpos, qvel, qfrc)
    # MuJoCo resets mjData on a bad state (qpos = qpos0, qvel = 0): treat as unstable
    if (qpos[pi[R.PI_Z]] == 0.0 and qvel[pi[R.PI_X]] == 0.0 and qvel[pi[R.PI_Z]] == 0.0
            and qvel[pi[R.PI_PITCH]] == 0.0):
        return False
    return ok


@kernel
def _plate_diagnostics(ps: np.ndarray, nsub: int) -> None:
    """Peak and tick-mean plate normal forces from the step's last force evaluation."""
    for p in range(4):
        fz = ps[K.PS_CONTACT + C.CS_PLATES + 3 * p + 1]
        if fz > ps[K.PS_FZ_PEAK + p]:
            ps[K.PS_FZ_PEAK + p] = fz
        ps[K.PS_FZ_MEAN + p] += fz / nsub


@kernel
def _restore(ps: np.ndarray, nq: int, qpos: np.ndarray, qvel: np.ndarray, ls_q: np.ndarray,
             ls_v: np.ndarray) -> None:
    """After a non-finite step: the state before it (non-finite entries → 0), also as the stage state; plate
    forces finite."""
    for i in range(nq):
        qpos[i] = ps[K.PS_BAK_Q + i] if math.isfinite(ps[K.PS_BAK_Q + i]) else 0.0
        qvel[i] = ps[K.PS_BAK_V + i] if math.isfinite(ps[K.PS_BAK_V + i]) else 0.0
        ls_q[i] = qpos[i]
        ls_v[i] = qvel[i]
    for k in range(12):
        v = ps[K.PS_CONTACT + C.CS_PLATES + k]
        if not math.isfinite(v):
            ps[K.PS_CONTACT + C.CS_PLATES + k] = 0.0


@kernel
def _finite_state(qpos: np.ndarray, qvel: np.ndarray, nq: int) -> bool:
    for i in range(nq):
        if not (abs(qpos[i]) < 1e6 and abs(qvel[i]) < 1e6):
            return False
    return True


@kernel
def physics_tick(pc: np.ndarray, ps: np.ndarray, pi: np.ndarray, qpos: np.ndarray, qvel: np.ndarray,
                 qacc: np.ndarray, qfrc_applied: np.ndarray, tau_ref: np.ndarray, noise: np.ndarray, do_pi: bool,
                 sensors: np.ndarray) -> int:
    """Advance the world by one 1 ms controller period (module docstring); returns a layout.ST_* code."""
    nq = pi[R.PI_NQ]
    last_stage = pi[K.PI_LAST_STAGE] != 0
    ls_q = ps[K.PS_LS:K.PS_LS + K.NQ_MAX]
    ls_v = ps[K.PS_LS + K.LS_V:K.PS_LS + K.LS_V + K.NQ_MAX]
    as_ = ps[K.PS_ACT:K.PS_ACT + A.N_AS]
    # the state that the PI loop, the stop checks and the sensors see
    sq, sv = (ls_q, ls_v) if last_stage else (qpos, qvel)
    if do_pi:
        if last_stage:
            ls = ps[K.PS_LS:K.PS_LS + K.N_LS]
            qm, qdm = ls[K.LS_QM:K.LS_QM + A.N_ACT], ls[K.LS_QDM:K.LS_QDM + A.N_ACT]
        else:
            qm, qdm = as_[A.AS_QM:A.AS_QM + A.N_ACT], as_[A.AS_QDM:A.AS_QDM + A.N_ACT]
        A.pi_update_all(pc[K.PC_ACT:K.PC_ACT + A.N_AP], as_, pi, sq, sv, qm, qdm, tau_ref, noise,
                        pi[K.PI_ACT] == K.ACT_IDEAL)
    status = L.ST_OK
    nsub = pi[K.PI_NSUB]
    for p in range(4):
        ps[K.PS_FZ_MEAN + p] = 0.0
    for _ in range(nsub):
        for i in range(nq):
            ps[K.PS_BAK_Q + i] = qpos[i]
            ps[K.PS_BAK_V + i] = qvel[i]
        ok = _one_step(pc, ps, pi, qpos, qvel, qacc, qfrc_applied)
        if pi[K.PI_CONTACT] == K.CONTACT_MUJOCO:
            _mujoco_plates(ps, pi)
        _plate_diagnostics(ps, nsub)
        ps[K.PS_NSTEP] += 1.0
        ps[K.PS_TIME] = ps[K.PS_NSTEP] * pc[K.PC_DT]
        if ok and last_stage and not _finite_state(qpos, qvel, nq):
            ok = False
        status = R.check_stop(pi, pc, sq, sv) if ok else L.ST_UNSTABLE
        if status == L.ST_UNSTABLE:          # restore the last state; zero whatever was already non-finite
            _restore(ps, nq, qpos, qvel, ls_q, ls_v)
        if status != L.ST_OK:
            break
    plates = ps[K.PS_CONTACT + C.CS_PLATES:K.PS_CONTACT + C.CS_PLATES + 12]
    R.read_sensors(pi, pc, sq, sv, ps[K.PS_TIME], plates, sensors)
    return status


def _check_choice(name: str, value: Any, choices: tuple) -> None:
    if value not in choices:
        raise ValueError(f"{name} must be one of {choices}, got {value!r}")


def resolve_settings(fidelity: str, **options: Any) -> dict[str, Any]:
    """The physics settings of :class:`Physics` (``Physics.settings``): the profile's defaults for the options given
    as ``None``, validated. Raises ValueError on an unknown value or an impossible combination."""
    _check_choice("fidelity", fidelity, FIDELITIES)
    prof = PROFILES[fidelity]
    st = {k: prof[k] if options.get(k) is None else options[k]
          for k in ("contact", "actuators", "integrator", "timestep", "contact_state")}
    if options.get("contact_state") is None and st["integrator"] not in ("rk4", "rk4_frozen"):
        st["contact_state"] = "accepted"        # a one-stage integrator has no last stage to feed
    _check_choice("contact", st["contact"], CONTACTS)
    _check_choice("actuators", st["actuators"], ACTUATORS)
    _check_choice("integrator", st["integrator"], INTEGRATORS)
    _check_choice("contact_state", st["contact_state"], CONTACT_STATES)
    _check_choice("friction_sign", options["friction_sign"], tuple(A.FRICTION_SIGNS))
    if st["contact_state"] == "last_stage" and st["integrator"] not in ("rk4", "rk4_frozen"):
        raise ValueError(f"contact_state 'last_stage' needs RK4 stages (integrator 'rk4' or 'rk4_frozen'), got "
                         f"integrator {st['integrator']!r}: use contact_state='accepted'")
    if st["integrator"] == "rk4_frozen" and st["contact"] == "mujoco":
        raise ValueError("integrator 'rk4_frozen' needs the penalty contact (MuJoCo's contacts change within a "
                         "step): use integrator='rk4' with contact='mujoco'")
    dt = check_timestep(st["timestep"])
    refresh = options.get("inertia_refresh")
    if refresh is None:     # the profile's refresh interval [s] in steps of this timestep (>= 1)
        refresh = max(1, round(prof.get("inertia_refresh_interval", 0.0) / dt))
    if isinstance(refresh, bool) or not isinstance(refresh, (int, np.integer)) or refresh < 1:
        raise ValueError(f"inertia_refresh must be an integer >= 1, got {refresh!r}")
    weld_held = options.get("weld_held")
    out = {"fidelity": fidelity, "contact": st["contact"], "actuators": st["actuators"],
           "integrator": st["integrator"], "timestep": dt, "substeps": round(CONTROLLER_PERIOD / dt),
           "weld_waist": bool(options["weld_waist"]), "contact_state": st["contact_state"],
           "stiction_quirk": bool(options["stiction_quirk"]), "friction_sign": options["friction_sign"],
           "init_quirk": bool(options["init_quirk"])}
    if st["integrator"] == "rk4_frozen":
        out["inertia_refresh"] = int(refresh)
    out["weld_held"] = (dt > WELD_HELD_ABOVE_DT) if weld_held is None else bool(weld_held)
    return out


# ---------------------------------------------------------------------------------------------- Python object
class Physics:
    """COMAN in MuJoCo with the paper's contact and actuators; owns the model, data and the kernel arrays.

    Args:
        fidelity: ``"paper"`` or ``"fast"``: default contact/actuators/integrator/timestep (``PROFILES``).
        contact: ``"paper"`` (penalty law, docs/model.md#feet), ``"soft"`` (same law, ``SOFT_CONTACT``),
            ``"mujoco"`` (MuJoCo's own contacts; plate sensors give only Fz), ``"none"`` (no ground, diagnostics).
        actuators: ``"sea"`` (series-elastic motors + PI) or ``"ideal"`` (τ = τ_ref + noise).
        integrator: ``"implicitfast"``, ``"rk4"`` or ``"rk4_frozen"`` (module docstring; the paper default is
            ``"rk4_frozen"``, full ``"rk4"`` its accuracy reference).
        timestep: physics step [s]; must divide the 1 ms controller period (``PROFILES``).
        contact_state: ``"last_stage"`` (RK4 only: the contact state machine, stop checks, sensors and PI loop on the
            last RK4 stage state of the previous step, the original's order) or ``"accepted"`` (on the accepted state
            of the step); default: the profile's, ``"accepted"`` with a one-stage integrator. Why it matters:
            docs/model.md#the-originals-order-of-work-inside-one-step.
        weld_waist: weld WaistSag (torso rigid on the waist) instead of holding it by its SEA loop.
        weld_held: weld WaistYaw and the shoulder roll/yaw joints at their hold angles instead of holding them by
            their SEA loops (default: SEA-held, as in the original (docs/model.md#joints), for steps up to
            ``WELD_HELD_ABOVE_DT``; welded for longer steps such as the fast profile's 1 ms, where the stiff
            shoulder-yaw SEA is unstable).
        stiction_quirk: contact stiction quirk as coded (default) or the physical k_t variant (False).
        friction_sign: ``"code"`` (default, as coded) or ``"dissipative"`` joint Coulomb friction.
        init_quirk: reproduce the left-knee motor-velocity init quirk (default) or not.
        model_path: MJCF file (default: shipped ``assets/scene.xml``).
        inertia_refresh: ``"rk4_frozen"`` only: physics steps between forward evaluations that refresh the mass
            matrix and the bias forces (default: the profile's 0.5 ms in steps of ``timestep``, i.e. 8 at 62.5 µs
            and 4 at 125 µs; 1 = every step).

    Raises:
        ValueError: unknown option values, a bad timestep, or a missing/malformed model file.
    """

    def __init__(self, fidelity: str = "paper", *, contact: str | None = None, actuators: str | None = None,
                 integrator: str | None = None, timestep: float | None = None, weld_waist: bool = False,
                 weld_held: bool | None = None,
                 stiction_quirk: bool = True, friction_sign: str = "code", init_quirk: bool = True,
                 model_path: str | None = None, inertia_refresh: int | None = None,
                 contact_state: str | None = None) -> None:
        self.settings: dict[str, Any] = resolve_settings(
            fidelity, contact=contact, actuators=actuators, integrator=integrator, timestep=timestep,
            weld_waist=weld_waist, weld_held=weld_held, stiction_quirk=stiction_quirk, friction_sign=friction_sign,
            init_quirk=init_quirk, inertia_refresh=inertia_refresh, contact_state=contact_state)
        st = self.settings
        self.model: mujoco.MjModel = R.load_model(model_path, weld_waist=st["weld_waist"], weld_held=st["weld_held"],
                                                  mujoco_contact=(st["contact"] == "mujoco"))
        self.model.opt.timestep = st["timestep"]
        self.model.opt.integrator = (mujoco.mjtIntegrator.mjINT_IMPLICITFAST if st["integrator"] == "implicitfast"
                                     else mujoco.mjtIntegrator.mjINT_EULER)
        self.data: mujoco.MjData = mujoco.MjData(self.model)
        self.index = R.RobotIndex.from_model(self.model)
        if self.index.nq > K.NQ_MAX:
            raise ValueError(f"model has {self.index.nq} dofs, kernel supports at most {K.NQ_MAX}")
        self._init_quirk = st["init_quirk"]
        self.pi = self._kernel_pi()
        self.pc = self._kernel_pc()
        self.ps = np.zeros(K.N_PS)
        self.sensors = np.zeros(L.N_SENSORS)
        # MjData views, created once (they alias MuJoCo memory)
        self._qpos, self._qvel = self.data.qpos, self.data.qvel
        self._qacc, self._qfrc = self.data.qacc, self.data.qfrc_applied
        self.reset()

    def _kernel_pi(self) -> np.ndarray:
        """The int64 configuration array ``pi`` (arrays.INDICES) for these settings, model and data."""
        st = self.settings
        pi = np.zeros(K.N_PI, dtype=np.int64)
        pi[:R.N_PI_ROBOT] = R.robot_pi(self.index)
        pi[K.PI_FN_STEP], pi[K.PI_FN_FORWARD] = mjcapi.MJ_STEP, mjcapi.MJ_FORWARD
        pi[K.PI_MODEL], pi[K.PI_DATA] = mjcapi.model_address(self.model), mjcapi.data_address(self.data)
        pi[K.PI_NSUB] = st["substeps"]
        pi[K.PI_INTEG] = {"rk4": K.INTEG_RK4, "rk4_frozen": K.INTEG_RK4_FROZEN}.get(st["integrator"], K.INTEG_MJSTEP)
        pi[K.PI_LAST_STAGE] = 1 if st["contact_state"] == "last_stage" else 0
        pi[K.PI_FN_SOLVE] = mjcapi.MJ_SOLVEM
        pi[K.PI_REFRESH] = st.get("inertia_refresh", 1)
        pi[K.PI_CONTACT] = {"none": K.CONTACT_NONE, "paper": K.CONTACT_PENALTY, "soft": K.CONTACT_PENALTY,
                          "mujoco": K.CONTACT_MUJOCO}[st["contact"]]
        pi[K.PI_ACT] = K.ACT_IDEAL if st["actuators"] == "ideal" else K.ACT_SEA
        if st["contact"] == "mujoco":
            pi[K.PI_SENSOR_ADDR] = mjcapi.array_address(self.data.sensordata)
            pi[K.PI_NSENSOR] = int(self.model.nsensordata)
        fwd = (mjcapi.MJ_FORWARD,) if st["contact"] == "mujoco" else mjcapi.LEAN_FORWARD
        pi[K.PI_NFWD] = len(fwd)
        pi[K.PI_FWD:K.PI_FWD + len(fwd)] = fwd
        return pi

    def _kernel_pc(self) -> np.ndarray:
        """The float64 constants array ``pc`` (arrays.CONSTANTS) for these settings and model."""
        st = self.settings
        pc = np.zeros(K.N_PC)
        pc[:R.N_PC_ROBOT] = R.robot_pc(self.model)
        params = SOFT_CONTACT if st["contact"] == "soft" else C.PAPER_CONTACT
        pc[K.PC_CONTACT:K.PC_CONTACT + C.N_CP] = C.contact_pc(params, dt=st["timestep"],
                                                          stiction_quirk=st["stiction_quirk"])
        pc[K.PC_ACT:K.PC_ACT + A.N_AP] = A.actuator_pc(friction_sign=st["friction_sign"])
        pc[K.PC_DT] = st["timestep"]
        if st["integrator"] == "rk4_frozen":
            pc[K.PC_STIFF:K.PC_DAMP + K.NQ_MAX] = I.passive_table(self.model)
        return pc

    # -- kernel interface ------------------------------------------------------------------------------------------
    def kernel_args(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                   np.ndarray]:
        """(pc, ps, pi, qpos, qvel, qacc, qfrc_applied), ready for :func:`physics_tick`."""
        return self.pc, self.ps, self.pi, self._qpos, self._qvel, self._qacc, self._qfrc

    def reset(self, init: Mapping[str, float] | None = None) -> None:
        """Table I state (docs/parameter_sets.md#initial-state; ``init`` overrides layout.INIT_FIELDS entries), motors
        at the
        joint state (with the left-knee quirk unless disabled), PI states and u zero, all contact points sliding,
        time 0, sensors refreshed. ValueError on unknown or non-finite fields."""
        q, dq = R.initial_qpos_qvel(self.index, init)
        self.set_state(q, dq)

    def set_state(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Start a run from an arbitrary joint state (motors at the joint state, contacts sliding, time 0; the last
        stage state is this state)."""
        qpos = np.asarray(qpos, dtype=np.float64)
        qvel = np.asarray(qvel, dtype=np.float64)
        if qpos.shape != (self.model.nq,) or qvel.shape != (self.model.nv,):
            raise ValueError(f"state must have shapes ({self.model.nq},), got {qpos.shape}, {qvel.shape}")
        mujoco.mj_resetData(self.model, self.data)
        self._qpos[:] = qpos
        self._qvel[:] = qvel
        self.ps[:] = 0.0
        C.reset_contact_state(self.ps[K.PS_CONTACT:K.PS_CONTACT + C.N_CS])
        qa = np.zeros(A.N_ACT)
        dqa = np.zeros(A.N_ACT)
        for a in range(A.N_ACT):
            if a < L.N_JOINTS:
                j = self.index.joints[a]
            elif a == A.A_WAIST:
                j = self.index.waist
            else:
                j = self.index.held[a - A.A_HELD0]
            if j >= 0:
                qa[a], dqa[a] = qpos[j], qvel[j]
        as_ = self.ps[K.PS_ACT:K.PS_ACT + A.N_AS]
        A.reset_actuator_state(as_, qa, dqa, init_quirk=self._init_quirk)
        I.store_stage_state(self.ps, self.index.nq, self._qpos, self._qvel, as_[A.AS_QM:A.AS_QM + A.N_ACT],
                            as_[A.AS_QDM:A.AS_QDM + A.N_ACT])      # the stage state after a reset is y_0
        mujoco.mj_forward(self.model, self.data)
        R.read_sensors(self.pi, self.pc, self._qpos, self._qvel, 0.0,
                       self.ps[K.PS_CONTACT + C.CS_PLATES:K.PS_CONTACT + C.CS_PLATES + 12], self.sensors)

    def tick(self, tau_ref: np.ndarray, noise: np.ndarray, do_pi: bool = True) -> int:
        """One :func:`physics_tick` (1 ms); returns its layout.ST_* status."""
        tau_ref = np.ascontiguousarray(tau_ref, dtype=np.float64)
        noise = np.ascontiguousarray(noise, dtype=np.float64)
        if tau_ref.shape != (L.N_JOINTS,) or noise.shape != (A.N_NOISY,):
            raise ValueError(f"tau_ref must be float64[{L.N_JOINTS}] and noise float64[{A.N_NOISY}]")
        return int(physics_tick(self.pc, self.ps, self.pi, self._qpos, self._qvel, self._qacc, self._qfrc, tau_ref,
                                noise, bool(do_pi), self.sensors))

    @property
    def time(self) -> float:
        """Simulated time since reset [s]."""
        return float(self.ps[K.PS_TIME])

    # -- diagnostics -------------------------------------------------------------------------------------------------
    @property
    def plate_forces(self) -> np.ndarray:
        """(Fx, Fz, My) of the last step's ground wrench on sole R, toe R, sole L, toe L: float64[4, 3] (copy)."""
        return self.ps[K.PS_CONTACT + C.CS_PLATES:K.PS_CONTACT + C.CS_PLATES + 12].reshape(4, 3).copy()

    @property
    def peak_plate_forces(self) -> np.ndarray:
        """Peak normal force of each plate (sole R, toe R, sole L, toe L) over all physics steps since reset [N]."""
        return self.ps[K.PS_FZ_PEAK:K.PS_FZ_PEAK + 4].copy()

    @property
    def tick_mean_plate_forces(self) -> np.ndarray:
        """Plate normal forces (sole R, toe R, sole L, toe L) averaged over the last tick's physics steps [N]."""
        return self.ps[K.PS_FZ_MEAN:K.PS_FZ_MEAN + 4].copy()

    @property
    def motor_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q_m, q̇_m) of the motors (actuator order: JOINT_NAMES, WaistSag, held joints), copies."""
        as_ = self.ps[K.PS_ACT:K.PS_ACT + A.N_AS]
        return as_[A.AS_QM:A.AS_QM + A.N_ACT].copy(), as_[A.AS_QDM:A.AS_QDM + A.N_ACT].copy()

    @property
    def joint_torques(self) -> np.ndarray:
        """Last applied actuator torques [N·m] (actuator order), copy."""
        return self.ps[K.PS_ACT + A.AS_TAU:K.PS_ACT + A.AS_TAU + A.N_ACT].copy()

    def contact_rows(self) -> np.ndarray:
        """Per-row contact state: float64[14, 5] (mode, anchor, filtered Fn, filtered T, filtered v), copy."""
        return self.ps[K.PS_CONTACT:K.PS_CONTACT + C.CS_PLATES].reshape(C.N_ROWS, C.CS_STRIDE).copy()

    @property
    def last_stage_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q, q̇) of the last RK4 stage's evaluation point, y_{n−1} + Δt·k₃ of the last step (the reset state before
        the first step), copies; what ``contact_state="last_stage"`` feeds the contact states, sensors and checks."""
        ls, nq = self.ps[K.PS_LS:K.PS_LS + K.N_LS], self.index.nq
        return ls[:nq].copy(), ls[K.LS_V:K.LS_V + nq].copy()

    @property
    def contact_row_steps(self) -> tuple[float, float]:
        """(row-steps on the ground, row-steps in stiction) since reset: each physics step adds, per contact row,
        its mode right after the contact state machine ran."""
        return float(self.ps[K.PS_ROW_STEPS]), float(self.ps[K.PS_ROW_STEPS + 1])

    @property
    def stiction_share(self) -> float:
        """Share of the contact rows' time on the ground spent in stiction since reset [-] (NaN before contact)."""
        on, stuck = self.contact_row_steps
        return stuck / on if on > 0 else float("nan")


# ---------------------------------------------------------------------------------------------- diagnostic driver
@njit(cache=True)
def pd_hold_kernel(body: tuple, gains: tuple, nodes: np.ndarray, n_ticks: int, logs: tuple) -> int:
    """Run ``n_ticks`` ticks with τ_ref = kp·(q_target − q) − kd·q̇ from the sensors (a stand-in controller for
    tests and benchmarks), torque noise from ``nodes`` (:func:`actuators.noise_at`; zeros for no noise).

    Args:
        body: (pc, ps, pi, qpos, qvel, qacc, qfrc, sensors): :meth:`Physics.kernel_args` and the sensors.
        gains: (q_target, kp, kd), float64[10] each [rad, N·m/rad, N·m·s/rad].
        nodes: torque-noise nodes (:func:`actuators.torque_noise_nodes`).
        n_ticks: ticks to run.
        logs: (log_q, log_f): qpos (``log_q[k, :nq]``) and the 4 plate normal forces averaged over the tick
            (``log_f[k]``), written after each tick.

    Returns the number of ticks completed (< n_ticks if a stop condition fired).
    """
    pc, ps, pi, qpos, qvel, qacc, qfrc, sensors = body
    q_target, kp, kd = gains
    log_q, log_f = logs
    tau = np.zeros(L.N_JOINTS)
    noise = np.zeros(A.N_NOISY)
    nq = pi[R.PI_NQ]
    for k in range(n_ticks):
        for j in range(L.N_JOINTS):
            tau[j] = kp[j] * (q_target[j] - sensors[L.S_Q + j]) - kd[j] * sensors[L.S_DQ + j]
        A.noise_at(nodes, ps[K.PS_TIME], noise)
        st = physics_tick(pc, ps, pi, qpos, qvel, qacc, qfrc, tau, noise, k > 0, sensors)
        for i in range(nq):
            log_q[k, i] = qpos[i]
        for p in range(4):
            log_f[k, p] = ps[K.PS_FZ_MEAN + p]
        if st != L.ST_OK:
            return k
    return n_ticks
