"""The options every eval and train command shares, spelled the same everywhere, and their small helpers.

* ``--params NAME|PATH``: a shipped parameter set by name (``paper``, ``tracking``, ... = ``assets/params/NAME.json``)
  or a parameter file;
* ``--seeds N``: how many noise seeds;
* ``--out DIR``: the output folder, by default ``runs/<command>`` (``eval/results/`` only when asked for);
* ``--workers auto|K|0``: local worker processes (auto = one per core; 0 = in this process).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
"""The repository root (the checkout this package runs from)."""
RUNS = Path("runs")
"""Where commands write by default (relative to the working directory; gitignored)."""
COMPILE_NOTICE = "compiling kernels (first run only, ~25 s)…"


def repo_relative(path: str | Path) -> str:
    """``path`` relative to the repository root when it lies inside it, else as given: the provenance that committed
    results record, so that it holds on every checkout."""
    p = Path(path)
    try:
        return str(p.resolve().relative_to(ROOT)) if p.is_absolute() else str(path)
    except ValueError:
        return str(path)


def shipped_sets() -> list[str]:
    """Names of the parameter sets shipped in ``assets/params`` (file stems)."""
    from coman_run_env import assets_dir

    return sorted(p.stem for p in (assets_dir() / "params").glob("*.json"))


def params_file(spec: str) -> Path:
    """The parameter file of ``--params``: ``spec`` itself if it is a file, else the shipped set of that name.

    Raises ValueError naming the shipped sets when it is neither.
    """
    from coman_run_env import assets_dir

    if Path(spec).is_file():
        return Path(spec).resolve()
    shipped = assets_dir() / "params" / f"{spec}.json"
    if "/" not in spec and shipped.is_file():
        return shipped
    raise ValueError(f"{spec!r} is neither a parameter file nor a shipped set ({', '.join(shipped_sets())})")


def load_params(spec: str, fidelity: str | None = None) -> Any:
    """The ControllerParams of ``--params`` (a name or a path; :func:`params_file`)."""
    from coman_run_env import ControllerParams

    return ControllerParams.load(params_file(spec), fidelity=fidelity)


def check_params(ap: argparse.ArgumentParser, spec: str, fidelity: str | None = None) -> str:
    """Validate ``--params`` in the parent process (argparse error, exit 2); return the resolved file as a string."""
    try:
        path = params_file(spec)
        load_params(str(path), fidelity)
    except (ValueError, OSError, KeyError, TypeError) as e:
        ap.error(f"--params: cannot load {spec}: {e}")
    return str(path)


def add_params_argument(ap: argparse.ArgumentParser, default: str | None, multiple: bool = False) -> None:
    """``--params NAME|PATH`` (``multiple``: one or more)."""
    what = "parameter sets" if multiple else "parameter set"
    ap.add_argument("--params", default=default, nargs="+" if multiple else None, metavar="NAME|PATH",
                    help=f"{what}: a shipped name (e.g. paper, tracking) or a parameter file"
                         + (f" (default {default})" if default else ""))


def workers_value(text: str) -> int:
    """argparse type of ``--workers``: ``auto`` (one per core), or an integer >= 0 (0: in this process)."""
    if text == "auto":
        from baselines.optim.pool import default_workers

        return default_workers()
    try:
        return nonneg_int(text)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"expected auto or an integer >= 0, got {text!r}") from None


def add_workers_argument(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--workers", type=workers_value, default="auto",
                    help="worker processes: auto (one per core), K, or 0 (in this process) (default auto)")


def add_out_argument(ap: argparse.ArgumentParser, command: str) -> None:
    """``--out DIR``, default ``runs/<command>``."""
    ap.add_argument("--out", type=Path, default=RUNS / command, help=f"output folder (default runs/{command})")


def add_run_arguments(ap: argparse.ArgumentParser, command: str) -> None:
    """The execution options of the eval commands: ``--workers``, ``--fidelity``, ``--timestep``,
    ``--contact-state``, ``--out``."""
    add_workers_argument(ap)
    ap.add_argument("--fidelity", choices=("paper", "fast"), default="paper", help="simulator fidelity profile")
    add_timestep_argument(ap)
    add_contact_state_argument(ap)
    add_out_argument(ap, command)


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        v = int(text)
    except ValueError:
        v = 0
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}")
    return v


def add_seeds_argument(ap: argparse.ArgumentParser, default: int, what: str = "noise seeds") -> None:
    ap.add_argument("--seeds", type=positive_int, default=default, help=f"{what} (default {default})")


def add_timestep_argument(ap: argparse.ArgumentParser) -> None:
    """``--timestep SECONDS``: the physics step, overriding the fidelity profile's."""
    ap.add_argument("--timestep", type=physics_step, default=None, metavar="SECONDS",
                    help="physics step [s], dividing 1 ms (default: the fidelity profile's)")


def add_contact_state_argument(ap: argparse.ArgumentParser) -> None:
    """``--contact-state accepted|last_stage``: where the contact state machine, sensors and stop checks look
    (docs/model.md#the-originals-order-of-work-inside-one-step), overriding the fidelity profile's."""
    ap.add_argument("--contact-state", choices=("accepted", "last_stage"), default=None,
                    help="contact-state arrangement: accepted state or last RK4 stage (default: the profile's)")


def physics_options(job: dict) -> dict:
    """The physics keyword arguments of a job (``simulate(**...)``): its ``timestep`` and ``contact_state`` when
    given."""
    out: dict = {} if job.get("timestep") is None else {"timestep": float(job["timestep"])}
    if job.get("contact_state") is not None:
        out["contact_state"] = str(job["contact_state"])
    return out


def _finite_number(text: str, what: str, allow_zero: bool) -> float:
    """Parse ``text`` as a finite number > 0 (or ≥ 0 with ``allow_zero``) for argparse; ``what`` names it."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
    if not (math.isfinite(v) and (v >= 0 if allow_zero else v > 0)):
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
    return v


def positive_speed(text: str) -> float:
    """argparse type: a finite speed > 0 [m/s]."""
    return _finite_number(text, "a speed > 0 m/s", allow_zero=False)


def nonneg_seconds(text: str) -> float:
    """argparse type: a finite number of seconds >= 0."""
    return _finite_number(text, "a number of seconds >= 0", allow_zero=True)


def positive_seconds(text: str) -> float:
    """argparse type: a finite number of seconds > 0."""
    return _finite_number(text, "a number of seconds > 0", allow_zero=False)


def physics_step(text: str) -> float:
    """argparse type: a physics step [s] > 0 that divides the 1 ms controller period."""
    from coman_run_env.body.physics import timestep_argument

    return timestep_argument(text)


def nonneg_int(text: str) -> int:
    """argparse type: an integer >= 0."""
    try:
        v = int(text)
    except ValueError:
        v = -1
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}")
    return v


def failure_printer(runs: list[dict], failed: list[dict], n_jobs: int, label: Callable[[dict], str],
                    save: Callable[[bool], None]) -> Callable[[dict, str], None]:
    """The ``on_failure`` callback of :func:`~baselines.optim.pool.run_jobs` shared by the eval commands: record the
    failed job, print a progress line ``[done/total] <label(job)>: FAILED <error>``, save the partial results."""

    def on_failure(job: dict, err: str) -> None:
        failed.append({**job, "error": err})
        print(f"[{len(runs) + len(failed):4d}/{n_jobs}] {label(job)}: FAILED {err}", flush=True)
        save(False)

    return on_failure


def kernels_compiled() -> bool:
    """Whether numba's on-disk cache for this source tree holds compiled kernels (``coman_run_env`` keys the cache
    by a hash of its sources, so an edit counts as a first run)."""
    import coman_run_env  # noqa: F401  (sets NUMBA_CACHE_DIR)

    cache = os.environ.get("NUMBA_CACHE_DIR")
    return bool(cache) and any(Path(cache).rglob("*.nbi"))


def announce_compilation() -> bool:
    """Print :data:`COMPILE_NOTICE` to stderr when the kernels are not compiled yet; return whether it did."""
    if kernels_compiled():
        return False
    print(COMPILE_NOTICE, file=sys.stderr, flush=True)
    return True


def write_json(path: Path, data: Any) -> None:
    """Write ``data`` as JSON atomically (temporary file + rename); NaN and inf become null, numpy types plain."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(json.dumps(jsonable(data), indent=1, allow_nan=False))
    os.replace(tmp, path)


def jsonable(x: Any) -> Any:
    """``x`` with numpy scalars and arrays made plain and non-finite floats made None."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, (np.floating, float)):
        f = float(x)
        return f if math.isfinite(f) else None
    if isinstance(x, np.integer):
        return int(x)
    return x
