"""The benchmark's evaluation: held-out episodes, the law on the same episodes, the statistics and the verdict.

Protocol (docs/rl.md#evaluation): every trained run and the law (the shipped controller, a zero residual) are scored on
the same held-out episodes, :meth:`~baselines.rl.protocol.Protocol.heldout_episodes` (20 commands × 5 noise seeds,
disjoint from the training episodes and from the model-selection seeds by construction), with deterministic actions;
the same (command, noise) pair for every contender (common random numbers). Per episode: the paper's fitness, the
RMS of the 1 s mean speed against the 1 s mean command from t = 5 s [m/s] (the matched error that the fitness and the
training reward score, :func:`~baselines.rl.metrics.matched_tracking_rms`; the verdict's), the same against the
command itself (``eval.track``'s measure, reported beside it) and whether it fell.

Statistics (:func:`summarise`):

* IQM of the fitness over runs × episodes with stratified-bootstrap 95 % CIs (rliable), and the probability of
  improvement over the law (rliable; per episode the share of runs beating the law, averaged);
* paired differences against the law, agent − law per (run, episode), averaged: fitness and both tracking RMS, with a
  two-level percentile bootstrap (runs, then episodes, resampled with replacement) 95 % CI;
* fall rates with Clopper–Pearson (exact binomial) 95 % intervals, the agent's pooled over runs × episodes.

:func:`benchmark_verdict` applies the acceptance test: "beats the law" when the paired ΔRMS ≤ −0.005 m/s with its
whole CI below 0, the agent's fall-rate upper bound ≤ the law's fall rate + 1 point, and the paired fitness
difference's CI lower bound > 0.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from baselines.rl.metrics import finite_mean

__all__ = ["EpisodeScores", "VerdictRule", "VERDICT", "Verdict", "paired_bootstrap", "clopper_pearson",
           "summarise", "run_summary", "benchmark_verdict", "format_summary", "format_run", "row_report",
           "score_matrix"]

BOOTSTRAP_REPS = 5000
BOOTSTRAP_SEED = 0
RLIABLE_REPS = 1000


class VerdictRule(NamedTuple):
    """Thresholds of the acceptance test (docs/rl.md#the-verdict)."""

    max_delta_rms: float = -0.005       # paired ΔRMS of the 1 s means must be ≤ this [m/s], CI wholly below 0
    fall_margin: float = 0.01           # agent fall-rate upper 95 % bound ≤ the law's rate + this [-]
    min_fitness_ci_low: float = 0.0     # paired fitness difference: CI lower bound > this [-]


VERDICT = VerdictRule()


@dataclass
class EpisodeScores:
    """Per-episode scores of one contender: arrays of shape (runs, episodes) (the law: one run).

    fitness [-]; rms [m/s], the matched tracking RMS (NaN when the episode fell before the tracking window); fell
    (bool); rms_cmd [m/s], the tracking RMS against the command itself.
    """

    fitness: np.ndarray
    rms: np.ndarray
    fell: np.ndarray
    rms_cmd: np.ndarray

    @classmethod
    def stack(cls, runs: Sequence[EpisodeScores]) -> EpisodeScores:
        """The runs of one learner (each with the same episodes) as one (runs, episodes) set."""
        return cls(*(np.concatenate([getattr(r, f) for r in runs]) for f in ("fitness", "rms", "fell", "rms_cmd")))

    def run(self, i: int) -> EpisodeScores:
        """Run ``i`` alone, as a (1, episodes) set."""
        return EpisodeScores(*(getattr(self, f)[i:i + 1] for f in ("fitness", "rms", "fell", "rms_cmd")))

    @classmethod
    def from_results(cls, results: Sequence[Sequence[dict[str, Any]]]) -> EpisodeScores:
        """From ``[run][episode]`` dicts of :class:`~baselines.rl.episodes.EpisodeResult` fields."""
        return cls(*score_matrix(results))


def score_matrix(results: Sequence[Sequence[dict[str, Any]]]) -> tuple[np.ndarray, ...]:
    """(fitness, matched tracking RMS, fell, tracking RMS against the command) arrays (runs, episodes) from per-run
    lists of episode result dicts."""
    if not results or len({len(r) for r in results}) != 1 or not results[0]:
        raise ValueError("every run must have the same, non-zero number of episodes")
    fit = np.array([[float(e["fitness"]) for e in r] for r in results])
    rms = np.array([[float(e["matched_rms"]) for e in r] for r in results])
    fell = np.array([[bool(e["fell"]) for e in r] for r in results])
    rms_cmd = np.array([[float(e["tracking_rms"]) for e in r] for r in results])
    return fit, rms, fell, rms_cmd


def paired_bootstrap(delta: np.ndarray, reps: int = BOOTSTRAP_REPS, seed: int = BOOTSTRAP_SEED,
                     level: float = 0.95) -> tuple[float, float, float]:
    """(mean, CI low, CI high) of the mean of paired differences ``delta`` (runs, episodes): percentile bootstrap
    resampling runs, then episodes, with replacement; pairs with a NaN are left out. Seeded: reproducible."""
    d = np.asarray(delta, dtype=np.float64)
    if d.ndim != 2:
        raise ValueError(f"delta must be (runs, episodes), got shape {d.shape}")
    ok = np.isfinite(d)
    if not ok.any():
        return math.nan, math.nan, math.nan
    mean = float(d[ok].mean())
    rng = np.random.default_rng(seed)
    n_r, n_e = d.shape
    rr = rng.integers(0, n_r, size=(reps, n_r))
    ee = rng.integers(0, n_e, size=(reps, n_e))
    vals = np.where(ok, d, 0.0)[rr[:, :, None], ee[:, None, :]]          # (reps, runs, episodes)
    counts = ok[rr[:, :, None], ee[:, None, :]].sum(axis=(1, 2))
    boot = vals.sum(axis=(1, 2)) / np.maximum(counts, 1)
    a = (1.0 - level) / 2.0
    lo, hi = np.quantile(boot, [a, 1.0 - a])
    return mean, float(lo), float(hi)


def clopper_pearson(k: int, n: int, level: float = 0.95) -> tuple[float, float, float]:
    """(rate, low, high): k events in n trials with the exact (Clopper–Pearson) interval (scipy.stats.binomtest)."""
    from scipy.stats import binomtest

    if n <= 0:
        return math.nan, math.nan, math.nan
    ci = binomtest(int(k), int(n)).proportion_ci(confidence_level=level, method="exact")
    return k / n, float(ci.low), float(ci.high)


def _stratified(x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One stratified-bootstrap resample of ``x`` (runs, tasks): the runs resampled with replacement within each
    task (column), as rliable's ``StratifiedBootstrap`` with ``task_bootstrap=False``."""
    n_r, n_t = x.shape
    return x[rng.integers(0, n_r, size=(n_r, n_t)), np.arange(n_t)[None, :]]


def _rliable(agent: np.ndarray, law: np.ndarray, reps: int, seed: int) -> dict[str, Any]:
    """IQM of the agent's and the law's fitness (``rliable.metrics.aggregate_iqm``) and the probability of
    improvement over the law (``rliable.metrics.probability_of_improvement``), with stratified-bootstrap 95 %
    percentile CIs. The resampling is done here: rliable 1.2's ``get_interval_estimates`` passes ``random_state`` to
    arch's bootstrap, which arch ≥ 7 renamed ``seed`` (TypeError)."""
    from rliable import metrics

    rng = np.random.default_rng(seed)
    boots = np.array([[metrics.aggregate_iqm(a), metrics.aggregate_iqm(b),
                       metrics.probability_of_improvement(a, b)]
                      for a, b in ((_stratified(agent, rng), _stratified(law, rng)) for _ in range(reps))])
    lo, hi = np.quantile(boots, [0.025, 0.975], axis=0)
    return {"iqm": float(metrics.aggregate_iqm(agent)), "iqm_ci": [float(lo[0]), float(hi[0])],
            "law_iqm": float(metrics.aggregate_iqm(law)), "law_iqm_ci": [float(lo[1]), float(hi[1])],
            "p_improvement": float(metrics.probability_of_improvement(agent, law)),
            "p_improvement_ci": [float(lo[2]), float(hi[2])]}


def summarise(agent: EpisodeScores, law: EpisodeScores, reps: int = BOOTSTRAP_REPS,
              seed: int = BOOTSTRAP_SEED) -> dict[str, Any]:
    """The statistics of one contender against the law on the same episodes (see the module docstring)."""
    if agent.fitness.shape[1] != law.fitness.shape[1] or law.fitness.shape[0] != 1:
        raise ValueError("the law must be one run over the agent's episodes")
    out: dict[str, Any] = {"runs": int(agent.fitness.shape[0]), "episodes": int(agent.fitness.shape[1])}
    out.update(_rliable(agent.fitness, law.fitness, min(reps, RLIABLE_REPS), seed))
    d_fit = paired_bootstrap(agent.fitness - law.fitness, reps, seed)
    d_rms = paired_bootstrap(agent.rms - law.rms, reps, seed)
    d_cmd = paired_bootstrap(agent.rms_cmd - law.rms_cmd, reps, seed)
    out["delta_fitness"], out["delta_fitness_ci"] = d_fit[0], [d_fit[1], d_fit[2]]
    out["delta_rms"], out["delta_rms_ci"] = d_rms[0], [d_rms[1], d_rms[2]]
    out["rms"], out["law_rms"] = finite_mean(agent.rms), finite_mean(law.rms)
    out["delta_rms_cmd"], out["delta_rms_cmd_ci"] = d_cmd[0], [d_cmd[1], d_cmd[2]]
    out["rms_cmd"], out["law_rms_cmd"] = finite_mean(agent.rms_cmd), finite_mean(law.rms_cmd)
    out["fitness_mean"], out["law_fitness_mean"] = float(agent.fitness.mean()), float(law.fitness.mean())
    fa = clopper_pearson(int(agent.fell.sum()), agent.fell.size)
    fl = clopper_pearson(int(law.fell.sum()), law.fell.size)
    out["fall_rate"], out["fall_rate_ci"] = fa[0], [fa[1], fa[2]]
    out["law_fall_rate"], out["law_fall_rate_ci"] = fl[0], [fl[1], fl[2]]
    return out


def run_summary(agent: EpisodeScores, law: EpisodeScores, reps: int = BOOTSTRAP_REPS,
                seed: int = BOOTSTRAP_SEED) -> dict[str, Any]:
    """One run's paired differences against the law (bootstrap over episodes) and its falls, taken from
    :func:`summarise`: how the runs that a row pools differ from each other. ``agent`` holds that one run."""
    if agent.fitness.shape[0] != 1:
        raise ValueError("one run of the agent")
    s = summarise(agent, law, reps, seed)
    return {**{k: s[k] for k in ("delta_fitness", "delta_fitness_ci", "delta_rms", "delta_rms_ci", "rms")},
            "falls": int(agent.fell.sum()), "episodes": s["episodes"]}


@dataclass
class Verdict:
    """The acceptance test's outcome: ``passed`` and one (name, passed, detail) line per criterion."""

    passed: bool
    checks: list[tuple[str, bool, str]]

    def __str__(self) -> str:
        lines = [f"VERDICT: {'beats the law' if self.passed else 'does not beat the law'}"]
        lines += [f"  [{'x' if ok else ' '}] {name}: {detail}" for name, ok, detail in self.checks]
        return "\n".join(lines)


def benchmark_verdict(summary: dict[str, Any], rule: VerdictRule = VERDICT) -> Verdict:
    """The acceptance test on a :func:`summarise` result (every criterion must hold)."""
    d, (d_lo, d_hi) = summary["delta_rms"], summary["delta_rms_ci"]
    rms_ok = bool(d <= rule.max_delta_rms and d_hi < 0.0)
    fall_hi, law_rate = summary["fall_rate_ci"][1], summary["law_fall_rate"]
    fall_ok = bool(fall_hi <= law_rate + rule.fall_margin)
    f_lo = summary["delta_fitness_ci"][0]
    fit_ok = bool(f_lo > rule.min_fitness_ci_low)
    checks = [
        ("tracking", rms_ok, f"paired ΔRMS {d:+.4f} m/s, 95 % CI [{d_lo:+.4f}, {d_hi:+.4f}] "
                             f"(need ≤ {rule.max_delta_rms:+.3f} and CI < 0)"),
        ("falls", fall_ok, f"fall rate {summary['fall_rate']:.1%}, upper 95 % bound {fall_hi:.1%} "
                           f"(need ≤ law {law_rate:.1%} + {rule.fall_margin:.0%})"),
        ("fitness", fit_ok, f"paired Δfitness {summary['delta_fitness']:+.1f}, 95 % CI "
                            f"[{f_lo:+.1f}, {summary['delta_fitness_ci'][1]:+.1f}] (need lower bound > "
                            f"{rule.min_fitness_ci_low:g})"),
    ]
    return Verdict(passed=rms_ok and fall_ok and fit_ok, checks=checks)


def format_summary(name: str, s: dict[str, Any]) -> str:
    """A few readable lines for one contender's :func:`summarise` result."""
    return "\n".join([
        f"{name}: {s['runs']} runs × {s['episodes']} held-out episodes",
        f"  fitness IQM {s['iqm']:.1f} [{s['iqm_ci'][0]:.1f}, {s['iqm_ci'][1]:.1f}] vs law {s['law_iqm']:.1f} "
        f"[{s['law_iqm_ci'][0]:.1f}, {s['law_iqm_ci'][1]:.1f}]; P(improvement) {s['p_improvement']:.2f} "
        f"[{s['p_improvement_ci'][0]:.2f}, {s['p_improvement_ci'][1]:.2f}]",
        f"  paired Δfitness {s['delta_fitness']:+.1f} [{s['delta_fitness_ci'][0]:+.1f}, "
        f"{s['delta_fitness_ci'][1]:+.1f}]; ΔRMS {s['delta_rms']:+.4f} m/s [{s['delta_rms_ci'][0]:+.4f}, "
        f"{s['delta_rms_ci'][1]:+.4f}] (RMS {s['rms']:.4f} vs law {s['law_rms']:.4f})",
        f"  against the command itself: ΔRMS {s['delta_rms_cmd']:+.4f} m/s [{s['delta_rms_cmd_ci'][0]:+.4f}, "
        f"{s['delta_rms_cmd_ci'][1]:+.4f}] (RMS {s['rms_cmd']:.4f} vs law {s['law_rms_cmd']:.4f})",
        f"  falls {s['fall_rate']:.1%} [{s['fall_rate_ci'][0]:.1%}, {s['fall_rate_ci'][1]:.1%}] vs law "
        f"{s['law_fall_rate']:.1%} [{s['law_fall_rate_ci'][0]:.1%}, {s['law_fall_rate_ci'][1]:.1%}]",
    ])


def format_run(name: str, s: dict[str, Any]) -> str:
    """One line for a :func:`run_summary` result."""
    return (f"  {name}: paired Δfitness {s['delta_fitness']:+.1f} [{s['delta_fitness_ci'][0]:+.1f}, "
            f"{s['delta_fitness_ci'][1]:+.1f}]; ΔRMS {s['delta_rms']:+.4f} m/s [{s['delta_rms_ci'][0]:+.4f}, "
            f"{s['delta_rms_ci'][1]:+.4f}] (RMS {s['rms']:.4f}); falls {s['falls']}/{s['episodes']}")


def format_reference(reference: str, s: dict[str, Any]) -> str:
    """One line for a contender's :func:`summarise` result against a reference contender other than the law (the
    preview track's reference; the verdict stays against the law)."""
    return (f"  against {reference}: paired Δfitness {s['delta_fitness']:+.1f} [{s['delta_fitness_ci'][0]:+.1f}, "
            f"{s['delta_fitness_ci'][1]:+.1f}]; ΔRMS {s['delta_rms']:+.4f} m/s [{s['delta_rms_ci'][0]:+.4f}, "
            f"{s['delta_rms_ci'][1]:+.4f}] (RMS {s['rms']:.4f} vs {s['law_rms']:.4f}); falls {s['fall_rate']:.1%} vs "
            f"{s['law_fall_rate']:.1%}")


def row_report(label: str, runs: Sequence[str], scores: EpisodeScores, law: EpisodeScores,
               reference: tuple[str, EpisodeScores] | None = None) -> tuple[dict[str, Any], list[str]]:
    """One benchmark row: the pooled :func:`summarise` result and its verdict, each run's :func:`run_summary` when
    the row pools several, and the paired comparison with ``reference`` ((label, scores) of another contender on the
    same episodes) when given. Returns (the row's report dict, its text lines)."""
    summary = summarise(scores, law)
    verdict = benchmark_verdict(summary)
    row: dict[str, Any] = {"runs": list(runs), "summary": summary, "passed": verdict.passed, "checks": verdict.checks}
    lines = [format_summary(label, summary)]
    if len(runs) > 1:
        per_run = [run_summary(scores.run(i), law) for i in range(len(runs))]
        row["per_run"] = dict(zip(runs, per_run, strict=True))
        lines += [format_run(str(r).rstrip("/").rsplit("/", 1)[-1], s) for r, s in zip(runs, per_run, strict=True)]
    if reference is not None:
        row["against_reference"] = summarise(scores, reference[1])
        lines.append(format_reference(reference[0], row["against_reference"]))
    return row, lines + [str(verdict)]
