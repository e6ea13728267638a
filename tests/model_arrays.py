"""The compiled model's dynamics arrays, recorded bit for bit.

Everything that the physics reads from the compiled MJCF: the tree, body frames, masses and inertias (after the
compiler fused the welded bodies), joint axes and springs, the geoms, sites and sensors, and the constants
``mj_setConst`` derives from them, for the three shapes the physics runs (all hinges kept, ``weld_held``, and
``mujoco_contact`` with its touch sensors). Names, visuals and ``opt.timestep`` / ``opt.integrator`` (set at load by
the fidelity profile) are left out, so the model file can be reorganised, renamed and restyled while
``tests/test_model.py`` checks that it still compiles to the same numbers.
A change to the model on purpose re-records the file in its own commit, which says why::

    python tests/model_arrays.py --write
"""

from __future__ import annotations

import argparse
from pathlib import Path

import mujoco
import numpy as np

MODEL_ARRAYS_FILE = Path(__file__).parent / "data" / "model_arrays.npz"
VARIANTS: dict[str, dict[str, bool]] = {"hinges": {}, "weld_held": {"weld_held": True},
                                         "mujoco_contact": {"mujoco_contact": True}}
FIELDS = (
    "body_parentid", "body_jntnum", "body_jntadr", "body_dofnum", "body_dofadr", "body_geomnum", "body_geomadr",
    "body_pos", "body_quat", "body_ipos", "body_iquat", "body_mass", "body_subtreemass", "body_inertia",
    "body_invweight0",
    "jnt_type", "jnt_qposadr", "jnt_dofadr", "jnt_bodyid", "jnt_pos", "jnt_axis", "jnt_stiffness", "jnt_limited",
    "dof_bodyid", "dof_jntid", "dof_parentid", "dof_damping", "dof_armature", "dof_frictionloss", "dof_invweight0",
    "qpos0", "qpos_spring",
    "geom_bodyid", "geom_type", "geom_size", "geom_pos", "geom_quat", "geom_contype", "geom_conaffinity",
    "geom_friction", "geom_solref", "geom_solimp", "geom_margin",
    "site_bodyid", "site_pos", "site_quat", "site_size", "sensor_type", "sensor_objid",
    "key_qpos",
)
"""MjModel arrays recorded per variant."""


def model_arrays(model: mujoco.MjModel) -> dict[str, np.ndarray]:
    """FIELDS of ``model`` plus the options that the runtime does not override (gravity, disable flags)."""
    out = {f: np.array(getattr(model, f)) for f in FIELDS}
    out["opt_gravity"] = np.array(model.opt.gravity)
    out["opt_disableflags"] = np.array(model.opt.disableflags)
    return out


def record() -> dict[str, np.ndarray]:
    """``variant/field`` -> array for every VARIANTS entry of the shipped model."""
    from coman_run_env.body import robot as R

    out: dict[str, np.ndarray] = {}
    for name, kwargs in VARIANTS.items():
        for field, arr in model_arrays(R.load_model(**kwargs)).items():
            out[f"{name}/{field}"] = arr
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help=f"record into {MODEL_ARRAYS_FILE}")
    args = ap.parse_args()
    arrays = record()
    if args.write:
        MODEL_ARRAYS_FILE.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(MODEL_ARRAYS_FILE, **arrays)
        print(f"wrote {len(arrays)} arrays to {MODEL_ARRAYS_FILE}")
    else:
        print(f"{len(arrays)} arrays; --write records them")


if __name__ == "__main__":
    main()
