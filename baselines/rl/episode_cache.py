"""Scored held-out episodes kept on disk, so that a report scores again only what changed.

The held-out evaluation scores every contender on the same 100 episodes of 70 s. Without a cache every report ran
the law and every run again (about 5 core-minutes per contender), and a crash lost all the episodes already scored.
:class:`EpisodeCache` keeps each scored episode as one JSON line, appended as soon as it is scored.

An entry is only reused under the same key:

* the code: a hash of the sources of ``coman_run_env`` and ``baselines/rl`` (all that an episode imports, the
  process pool aside), of ``assets/`` (model and parameter sets) and of the versions of the libraries an episode
  runs on (:func:`code_fingerprint`). Python sources enter as their syntax tree without docstrings, so an edit of
  comments, docstrings or layout keeps the cache; any other change to them starts a new cache file;
* the contender: ``"law"``, or a hash of the files at the top of its run directory (:func:`contender_fingerprint`).
  A run without its final artefact (an SB3 run without ``model.zip``, a linear run without ``linear.npz``) is not
  cached, because its policy is the newest checkpoint, which changes while it trains;
* the task (:meth:`~baselines.rl.protocol.TaskSpec.to_dict`) and the episode (command seed, noise seed).
"""

from __future__ import annotations

import ast
import hashlib
import json
from collections.abc import Mapping
from importlib import metadata
from pathlib import Path
from typing import Any

from baselines.rl.protocol import TaskSpec

__all__ = ["EpisodeCache", "code_fingerprint", "contender_fingerprint", "CODE_PATHS", "LIBRARIES"]

CODE_PATHS = ("coman_run_env", "baselines/rl", "assets")
"""What an episode's numbers depend on, relative to the repository root."""
CODE_SUFFIXES = (".py", ".toml", ".xml", ".json")
LIBRARIES = ("mujoco", "numba", "numpy", "gymnasium", "torch", "stable_baselines3", "sb3_contrib")
"""The libraries whose versions enter :func:`code_fingerprint`."""
_FINAL_ARTEFACT = {"cma_linear": "linear.npz", "preview_lead": None}
"""The file a finished run of each non-SB3 algorithm ends with (None: complete when written); SB3: ``model.zip``."""


def _version(name: str) -> str:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "absent"


def _code_text(path: Path) -> bytes:
    """What of a file enters :func:`code_fingerprint`: a Python source's syntax tree without docstrings (comments and
    layout are not in the tree), any other file's bytes."""
    raw = path.read_bytes()
    if path.suffix != ".py":
        return raw
    try:
        tree = ast.parse(raw)
    except SyntaxError:
        return raw
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
                    and isinstance(body[0].value.value, str):
                node.body = body[1:] or [ast.Pass()]
    return ast.dump(tree).encode()


def code_fingerprint(root: str | Path | None = None) -> str:
    """Hex hash of the sources and assets under ``root`` (default: this checkout) and the library versions."""
    from baselines.command_line import ROOT

    base = Path(root) if root is not None else ROOT
    h = hashlib.sha256()
    for top in CODE_PATHS:
        for path in sorted((base / top).rglob("*")):
            if path.is_file() and path.suffix in CODE_SUFFIXES and "__pycache__" not in path.parts:
                h.update(path.relative_to(base).as_posix().encode() + b"\0" + _code_text(path) + b"\0")
    for lib in LIBRARIES:
        h.update(f"{lib}={_version(lib)}\0".encode())
    return h.hexdigest()


def contender_fingerprint(run_dir: str | Path | None) -> str | None:
    """``"law"`` for ``None``; for a finished run, a hex hash of the files at the top of its directory; None for a
    run without its final artefact (module docstring)."""
    if run_dir is None:
        return "law"
    d = Path(run_dir)
    cfg_path = d / "config.json"
    if not cfg_path.is_file():
        return None
    algo = json.loads(cfg_path.read_text()).get("algo")
    final = _FINAL_ARTEFACT.get(algo, "model.zip")
    if final is not None and not (d / final).is_file():
        return None
    h = hashlib.sha256()
    for path in sorted(p for p in d.iterdir() if p.is_file()):
        h.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


class EpisodeCache:
    """Scored episodes in ``directory/<code fingerprint>.jsonl`` (module docstring).

    ``key`` gives an entry's key (None: not cacheable), ``get`` a stored result, ``put`` stores one (appended and
    flushed at once).
    """

    def __init__(self, directory: str | Path, code: str | None = None) -> None:
        self.code = code if code is not None else code_fingerprint()
        self.path = Path(directory) / f"{self.code[:20]}.jsonl"
        self._contenders: dict[str | None, str | None] = {}
        self._entries: dict[str, dict[str, Any]] = {}
        if self.path.exists():
            for line in self.path.read_text().splitlines():
                try:
                    row = json.loads(line)
                except json.JSONDecodeError:
                    continue                                # a line cut by a crash
                self._entries[row["key"]] = row["result"]

    def __len__(self) -> int:
        return len(self._entries)

    def key(self, run_dir: str | None, task: TaskSpec, seed: int, sim_seed: int) -> str | None:
        if run_dir not in self._contenders:
            self._contenders[run_dir] = contender_fingerprint(run_dir)
        who = self._contenders[run_dir]
        if who is None:
            return None
        blob = json.dumps({"contender": who, "task": task.to_dict(), "seed": int(seed), "sim_seed": int(sim_seed)},
                          sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()

    def get(self, key: str | None) -> dict[str, Any] | None:
        return None if key is None else self._entries.get(key)

    def put(self, key: str | None, result: Mapping[str, Any]) -> None:
        if key is None:
            return
        self._entries[key] = dict(result)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with self.path.open("a") as f:
            f.write(json.dumps({"key": key, "result": dict(result)}, default=float) + "\n")
            f.flush()
