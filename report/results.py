"""Suite records as tables with intervals: what ``python -m report dir=results/<suite>`` writes.

A record (``results/<suite>/<method>/seed<k>.json``, made by ``rl.suite``)
holds every test episode of one run. A run's score on a metric is its mean
per test scene; runs x scenes form the score matrix that rliable's
stratified bootstrap resamples (runs within each scene). Per method the
tables give the mean and the interquartile mean (IQM) with 95 % intervals,
and the probability that it improves on the baseline (PPO) with its interval,
beside the effort it spent (pushes, objects disturbed, their displacement).
For the NIEs a second table gives the paper's comparisons (against PPO, CPC|A
and RGB-D-K), and for every method its comparison with the random policy where
a suite has one, as probabilities of improvement on SR and SPL, with what each
95 % interval supports.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from cli import MissingInput
from data.atomic import write_json_atomic
from report import power
from rl.config import RANDOM
from rl.metrics import EFFORT_METRICS, OBJPLACE_METRICS

BOOTSTRAP_REPS = 5000
# a probability of improvement's resample runs a Mann-Whitney test per scene (scipy): seconds per
# thousand, so those intervals take fewer resamples than the means'
P_IMPROVEMENT_REPS = 2000
# where python -m report keeps the probabilities of improvement it computed, by the content of the
# two score matrices (git-ignored): a new record then recomputes only its own method's pairs. None
# (tests, make test-slow): computed every time.
P_IMPROVEMENT_CACHE: Path | None = None


def load_records(folder: str | Path) -> dict[str, list[dict]]:
    """{method: [record, one per seed]} of a suite's results folder."""
    folder = Path(folder)
    records: dict[str, list[dict]] = {}
    for path in sorted(folder.glob("*/seed*.json")):
        records.setdefault((record := read_record(path))["method"], []).append(record)
    if not records:
        raise MissingInput(f"{folder}: no <method>/seed<k>.json records; run `python -m rl.suite` first")
    return records


def read_record(path: Path) -> dict:
    """One record, strict: a truncated file or a NaN in it is one line naming the file (and field)."""
    from cli import UsageError
    from data.atomic import finite_or_none, non_finite

    fix = "rerun its suite run (delete the record first) or restore it from git"
    try:
        record = json.loads(path.read_text(), parse_constant=lambda c: float(c))
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise UsageError(f"{path}: truncated or not JSON ({err}); {fix}") from None
    if not isinstance(record, dict) or "method" not in record:
        raise UsageError(f"{path}: not a suite record (no method); {fix}")
    # a training curve has no success rate before its first episode ends: records made before they
    # were strict JSON wrote NaN there, which reads as None (no value), as records write it now
    record["curve"] = finite_or_none(record.get("curve", []))
    if (where := non_finite(record)) is not None:
        raise UsageError(f"{path}: {where} is not a finite number (NaN or infinity); {fix}")
    return record


def score_matrix(records: list[dict], metric: str) -> np.ndarray:
    """(runs, test scenes): each run's mean of ``metric`` over its episodes in each scene."""
    scenes = sorted({e["scene"] for r in records for e in r["episodes"]})
    return np.array([[np.mean([e[metric] for e in r["episodes"] if e["scene"] == s]) for s in scenes] for r in records])


def _interval_estimates(scores: dict, func, seed: int, reps: int | None = None) -> tuple[dict, dict]:
    """rliable's point estimates and 95 % intervals, the same on every call.

    rliable's StratifiedBootstrap draws from numpy's global generator (its
    ``random_state`` reaches only arch's own draws), so that generator is
    seeded here, and given back as it was.
    """
    from rliable import library as rly

    saved = np.random.get_state()  # noqa: NPY002 (the legacy global generator is what rliable draws from)
    np.random.seed(seed)  # noqa: NPY002
    try:
        reps = reps or BOOTSTRAP_REPS
        return rly.get_interval_estimates(scores, func, reps=reps, random_state=np.random.RandomState(seed))
    finally:
        np.random.set_state(saved)  # noqa: NPY002


def probability_of_improvement_fast(
    scores: np.ndarray, baseline: np.ndarray, seed: int = 0, reps: int | None = None
) -> tuple[float, float, float]:
    """rliable's probability of improvement of ``scores`` over ``baseline`` (runs x scenes) with its
    95 % percentile interval, as ``_interval_estimates({..: (scores, baseline)},
    metrics.probability_of_improvement, seed, reps)`` gives them, for all resamples at once.

    Per scene rliable takes scipy's Mann-Whitney U of X against Y over n_x n_y, that is
    P(X > Y) + P(X = Y) / 2 over all pairs of runs (0.5 where the two columns are equal, which this
    formula gives too), and averages over scenes. Its StratifiedIndependentBootstrap draws, per resample,
    ``np.random.choice(n_x, scores.shape)`` then ``np.random.choice(n_y, baseline.shape)`` from numpy's
    global generator seeded with ``seed``: the same draws here, in the same order, the generator given
    back as it was. A scene with a NaN among its drawn runs gives NaN, as scipy's does.
    """
    x, y = np.asarray(scores, dtype=np.float64), np.asarray(baseline, dtype=np.float64)
    if x.ndim != 2 or y.ndim != 2 or x.shape[1] != y.shape[1] or not x.size or not y.size:
        raise ValueError(f"score matrices of runs x the same scenes, not {x.shape} and {y.shape}")
    (nx, scenes), ny = x.shape, y.shape[0]
    reps = reps or BOOTSTRAP_REPS
    saved = np.random.get_state()  # noqa: NPY002 (rliable's bootstrap draws from the global generator)
    np.random.seed(seed)  # noqa: NPY002
    try:
        draws = [(np.random.choice(nx, x.shape), np.random.choice(ny, y.shape)) for _ in range(reps)]  # noqa: NPY002
    finally:
        np.random.set_state(saved)  # noqa: NPY002
    ix = np.stack([d[0] for d in draws])  # (resamples, runs drawn, scenes): which run of X
    iy = np.stack([d[1] for d in draws])
    # cx[r, c, i]: how often run i of X is drawn in resample r for scene c
    cx = (ix[..., None] == np.arange(nx)).sum(axis=1, dtype=np.float64)
    cy = (iy[..., None] == np.arange(ny)).sum(axis=1, dtype=np.float64)
    # wins[i, j, c]: run i of X against run j of Y on scene c
    wins = (x[:, None, :] > y[None, :, :]) + 0.5 * (x[:, None, :] == y[None, :, :])
    nan_x, nan_y = np.isnan(x), np.isnan(y)

    def improvement(cx: np.ndarray, cy: np.ndarray) -> np.ndarray:
        u = np.einsum("rci,ijc,rcj->rc", cx, wins, cy)  # U per resample and scene: integers and halves, exact
        u[(cx * nan_x.T > 0).any(axis=2) | (cy * nan_y.T > 0).any(axis=2)] = np.nan
        return (u / (nx * ny)).mean(axis=1)

    point = improvement(np.ones((1, scenes, nx)), np.ones((1, scenes, ny)))[0]
    alpha = (1.0 - 0.95) / 2  # arch's percentile interval, as rliable asks for it
    low, high = np.percentile(improvement(cx, cy), [100 * alpha, 100 * (1.0 - alpha)])
    return float(point), float(low), float(high)


def p_improvement(scores: np.ndarray, baseline: np.ndarray, seed: int = 0) -> tuple[float, float, float]:
    """rliable's probability that a run of ``scores`` beats a run of ``baseline`` (score matrices of
    runs x scenes), with its 95 % interval; one bootstrap per pair, so a pair gives the same numbers
    in every table that shows it."""
    from importlib.metadata import version

    reps = min(P_IMPROVEMENT_REPS, BOOTSTRAP_REPS)
    digest = hashlib.sha256(repr((scores.shape, baseline.shape, seed, reps, version("rliable"))).encode())
    digest.update(np.ascontiguousarray(scores, dtype=np.float64).tobytes())
    digest.update(np.ascontiguousarray(baseline, dtype=np.float64).tobytes())
    key, cache = digest.hexdigest(), _read_cache()
    if key not in cache:
        cache[key] = list(probability_of_improvement_fast(scores, baseline, seed, reps))
        if P_IMPROVEMENT_CACHE is not None:
            P_IMPROVEMENT_CACHE.parent.mkdir(parents=True, exist_ok=True)
            write_json_atomic(P_IMPROVEMENT_CACHE, cache)
    return tuple(cache[key])


def _read_cache() -> dict:
    if P_IMPROVEMENT_CACHE is None or not P_IMPROVEMENT_CACHE.exists():
        return {}
    try:
        return json.loads(P_IMPROVEMENT_CACHE.read_text())
    except json.JSONDecodeError:  # a cache, not data: start it again
        return {}


def same_episodes(a: list[dict], b: list[dict]) -> bool:
    """Whether two methods' records were tested on the same episodes: a probability of improvement pairs
    their runs scene by scene, which means nothing across episode sets (a planner on the first 100 of
    250 test episodes is tabled beside the others, not compared)."""
    ids = {frozenset(e.get("episode_id", k) for k, e in enumerate(r["episodes"])) for r in a + b}
    return len(ids) == 1


def summarise(records: dict[str, list[dict]], baseline: str = "rgbd", seed: int = 0) -> dict:
    """Per method: runs, episodes, mean and IQM of SR and SPL with 95 % intervals, FDT, effort, P(SR > baseline)."""
    from rliable import metrics

    def interval(scores: dict, func) -> dict:
        out = {}
        # one bootstrap per method: its interval does not depend on which other methods the table has
        for k, matrix in scores.items():
            point, ci = _interval_estimates({k: matrix}, func, seed)
            # one aggregate per call: the point is a scalar (or its 1-array), the interval its (low, high)
            out[k] = (float(np.ravel(point[k])[0]), *map(float, np.ravel(ci[k])[:2]))
        return out

    out = {m: {"runs": len(rs), "episodes": sum(len(r["episodes"]) for r in rs)} for m, rs in records.items()}
    for metric in ("success", "spl"):
        scores = {m: score_matrix(rs, metric) for m, rs in records.items()}
        for name, func in (("mean", metrics.aggregate_mean), ("iqm", metrics.aggregate_iqm)):
            for m, value in interval(scores, func).items():
                out[m][f"{metric}_{name}"] = value
        if baseline in scores and metric == "success":  # the table's column; SPL's is in the comparisons
            for m in scores:
                if m != baseline and same_episodes(records[m], records[baseline]):
                    p = out[m][f"{metric}_p_improvement"] = p_improvement(scores[m], scores[baseline], seed)
                    runs = len(records[m]), len(records[baseline])  # how much that verdict holds (report.power)
                    enough = min(runs) >= MIN_RUNS_FOR_VERDICT
                    out[m][f"{metric}_p_seeds_needed"] = power.seeds_needed(*p, *runs) if enough else None
                    out[m]["evidence"] = power.evidence(*runs)
    for m, rs in records.items():
        episodes = [e for r in rs for e in r["episodes"]]
        out[m]["fdt_mean"] = float(np.mean([e["fdt"] for e in episodes]))
        steps = float(np.mean([e.get("steps", np.nan) for e in episodes]))  # an early-End policy shows here
        out[m]["steps_mean"] = None if np.isnan(steps) else steps
        out[m]["per_run_success"] = [float(np.mean([e["success"] for e in r["episodes"]])) for r in rs]
        out[m] |= power.per_run(rs) | {"collapse": power.collapse_rate(out[m]["per_run_success"])}
        # the code that wrote each record and, where the record keeps it, the code its training ran at
        trained_at = {v for r in rs for v in r.get("train_code_versions") or [] if v}
        out[m]["code_versions"] = sorted({r["code_version"] for r in rs} | trained_at)
        for key in EFFORT_METRICS:  # None where some records predate the term
            value = float(np.mean([e.get(key, np.nan) for e in episodes]))
            out[m][key] = None if np.isnan(value) else value
        for key in OBJPLACE_METRICS:  # why ObjPlace agents fail: only where the records hold them
            if all(key in e for e in episodes):
                out[m][key] = float(np.mean([e[key] for e in episodes]))
    return out


# The paper's comparisons: each NIE variant against PPO, CPC|A and RGB-D-K, where a suite has them.
PAPER_BASELINES = ("rgbd", "cpca", "rgbd_k")
# A curriculum method names where it starts after this (objplace_d3's "nie-pretrained-from-d2" starts
# from a D2 policy); its fair baseline is PPO that started there too ("rgbd-from-d2").
CURRICULUM = "-from-"


def baselines_of(method: str) -> list[str]:
    """The methods an NIE method is compared with: the paper's baselines, and for a curriculum method
    the PPO of the same curriculum."""
    if CURRICULUM in method:
        return [*PAPER_BASELINES, "rgbd" + method[method.index(CURRICULUM) :]]
    return list(PAPER_BASELINES)


# A verdict needs this many runs on each side: the bootstrap resamples runs within each scene, so with
# fewer its interval holds no seed-to-seed spread (one run against one gives P's interval a width of 0).
MIN_RUNS_FOR_VERDICT = 3


def summarise_comparisons(
    records: dict[str, list[dict]], seed: int = 0, summary: dict | None = None, baseline: str = "rgbd"
) -> list[dict]:
    """For each NIE method (``nie...``) against each of its baselines in ``records`` (:func:`baselines_of`), and
    for every method against the random policy where a suite has one (``random``): the probability
    that a run of the method beats a run of the other, on SR and on SPL, with 95 % intervals, and
    what that interval supports: "better" (above 0.5), "worse" (below), or neither; no verdict where
    a side has fewer than MIN_RUNS_FOR_VERDICT runs.

    ``summary`` (:func:`summarise`'s, same records and seed) lends its P(SR > ``baseline``) values:
    the same numbers (one bootstrap per pair), not computed twice (each takes seconds)."""
    nies = sorted(m for m in records if m.startswith("nie"))
    out = [{"method": m, "versus": b} for m in nies for b in baselines_of(m) if b in records]
    if RANDOM in records:  # learnt at all?
        out += [{"method": m, "versus": RANDOM} for m in sorted(records) if m != RANDOM]
    out = [row for row in out if same_episodes(records[row["method"]], records[row["versus"]])]
    for metric in ("success", "spl"):
        scores = {m: score_matrix(rs, metric) for m, rs in records.items()}
        for row in out:
            known = (summary or {}).get(row["method"], {}).get(f"{metric}_p_improvement")
            if known is not None and row["versus"] == baseline:
                p, low, high = known
            else:
                p, low, high = p_improvement(scores[row["method"]], scores[row["versus"]], seed)
            row[f"{metric}_p_improvement"] = (p, low, high)
            runs = len(records[row["method"]]), len(records[row["versus"]])
            if min(runs) < MIN_RUNS_FOR_VERDICT:
                row[f"{metric}_verdict"] = f"too few runs ({runs[0]} vs {runs[1]})"
            else:
                row[f"{metric}_verdict"] = "better" if low > 0.5 else "worse" if high < 0.5 else "not resolved"
    # how much evidence each verdict holds and would need (report.power)
    per_run = {m: [float(np.mean([e["success"] for e in r["episodes"]])) for r in rs] for m, rs in records.items()}
    for row in out:
        row |= power.comparison_power(row, per_run, (len(records[row["method"]]), len(records[row["versus"]])))
    return out


def markdown_comparisons(comparisons: list[dict], labels: dict[str, str]) -> str:
    """The table of :func:`summarise_comparisons`."""
    lines = [
        "The paper's comparisons (each NIE against PPO, CPC|A and RGB-D-K, where the suite has them) and,",
        "where it has one, every method against the random policy: the probability that a run of the method",
        "beats a run of the other (0.5: no difference), with its 95 % interval, and what that interval supports",
        f"(none where a side has fewer than {MIN_RUNS_FOR_VERDICT} runs: the interval then lacks seed-to-seed spread).",
        "Seeds: the runs a side at which the observed P and its spread would give a 95 % verdict with 80 % power",
        "(report.power; for SR also the classic figure for the difference in mean SR, which a collapsed run",
        f"inflates). Evidence: exploratory below {power.CONFIRMATORY_RUNS} runs a side, confirmatory from there.",
        *(
            ["A curriculum NIE (started from another rung's policy) is also compared with PPO started alike."]
            if any(CURRICULUM in c["versus"] for c in comparisons)
            else []
        ),
        "",
        "| method | versus | P(SR better) | SR: 95 % supports | SR: seeds a side (P; mean) "
        "| P(SPL better) | SPL: 95 % supports | SPL: seeds a side | evidence |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for c in comparisons:
        sr, spl = c["success_p_improvement"], c["spl_p_improvement"]
        needed = (power.seeds_text(c.get(f"success_seeds_needed{k}")) for k in ("", "_mean"))
        seeds = "; ".join(needed)
        lines.append(
            f"| {labels.get(c['method'], c['method'])} | {labels.get(c['versus'], c['versus'])} "
            f"| {sr[0]:.2f} [{sr[1]:.2f}, {sr[2]:.2f}] | {c['success_verdict']} | {seeds} "
            f"| {spl[0]:.2f} [{spl[1]:.2f}, {spl[2]:.2f}] | {c['spl_verdict']} "
            f"| {power.seeds_text(c.get('spl_seeds_needed'))} | {c.get('evidence', '–')} |"
        )
    return "\n".join(lines) + "\n"


def with_learned_masks(records: dict[str, list[dict]]) -> dict[str, list[dict]]:
    """The records of methods also tested with the learned segmenter, their episodes those tests'."""
    return {
        m: [r | {"episodes": r["episodes_learned_seg"]} for r in rs]
        for m, rs in records.items()
        if all("episodes_learned_seg" in r for r in rs)
    }


def summarise_learned_masks(records: dict[str, list[dict]], seed: int = 0) -> dict:
    """Per method tested both ways: SR and SPL with the simulator's and with learned masks, and the
    drop in SR (simulator's minus learned, paired by run and scene), each with a 95 % interval."""
    from rliable import metrics

    learned = with_learned_masks(records)
    out = {}
    for m, rs in learned.items():
        scores = {}
        for metric in ("success", "spl"):
            scores[f"{metric}_ground_truth"] = score_matrix(records[m], metric)
            scores[f"{metric}_learned"] = score_matrix(rs, metric)
        scores["success_drop"] = scores["success_ground_truth"] - scores["success_learned"]
        point, ci = _interval_estimates(scores, metrics.aggregate_mean, seed)
        out[m] = {k: (float(np.ravel(point[k])[0]), *map(float, np.ravel(ci[k])[:2])) for k in scores}
        out[m]["runs"] = len(rs)
        out[m]["segmenters"] = sorted({r["test_learned_seg"]["segmenter"] for r in records[m]})
    return out


def markdown_learned_masks(summary: dict, labels: dict[str, str]) -> str:
    """The table of :func:`summarise_learned_masks`."""
    rows = [m for m in labels if m in summary] + [m for m in summary if m not in labels]
    segmenters = sorted({s for v in summary.values() for s in v["segmenters"]})
    lines = [
        "Tested again on the same episodes with the learned segmenter's masks "
        f"({', '.join(f'`{s}`' for s in segmenters)}) in place of the simulator's,",
        "for the keypoints and the segmentation stream (`rl.eval segmentation=learned`). Means in % with 95 %",
        "stratified bootstrap intervals; the drop in SR is paired by run and test scene.",
        "",
        "| method | runs | SR, simulator's masks | SR, learned masks | drop in SR (points) "
        "| SPL, simulator's masks | SPL, learned masks |",
        "|---|---|---|---|---|---|---|",
    ]
    for m in rows:
        s = summary[m]
        lines.append(
            f"| {labels.get(m, m)} | {s['runs']} | {_pct(s['success_ground_truth'])} | {_pct(s['success_learned'])} "
            f"| {_pct(s['success_drop'])} | {_pct(s['spl_ground_truth'])} | {_pct(s['spl_learned'])} |"
        )
    return "\n".join(lines) + "\n"


def _num(value: float | None, digits: int) -> str:
    return "–" if value is None else f"{value:.{digits}f}"


def _times(value: float | None, factor: float) -> float | None:
    return None if value is None else value * factor


def _pct(value: tuple[float, float, float]) -> str:
    point, low, high = value
    return f"{100 * point:.1f} [{100 * low:.1f}, {100 * high:.1f}]"


def markdown(summary: dict, suite: str, labels: dict[str, str], baseline: str = "rgbd") -> str:
    """The suite's table: one row per method, in the order of ``labels``."""
    rows = [m for m in labels if m in summary] + [m for m in summary if m not in labels]
    lines = [
        f"Suite `{suite}`, test split. SR and SPL in %, mean and IQM over runs with 95 % stratified bootstrap",
        f"intervals (rliable, {BOOTSTRAP_REPS} resamples, runs x test scenes); P(>{labels.get(baseline, baseline)}):",
        f"probability that a run of the method beats a run of the baseline on SR, with its interval "
        f"({min(P_IMPROVEMENT_REPS, BOOTSTRAP_REPS)} resamples).",
        "Steps: the mean episode length. Effort: per episode, pushes that went through, objects moved > 1 cm,",
        "their total displacement (m);",
        "iGibson's effort efficiency and Interactive Navigation Score (INS) where the records have them (rl.metrics).",
        "Masks at test time: the simulator's (ground truth) for every method here; RGB-D-S, RGB-D-K and the",
        "NIEs use them (PPO sees none); a table of learned masks follows where a suite has one.",
        "Collapsed: the runs below half the method's median SR, and their rate with its exact 95 % interval.",
    ]
    objplace = any("distractors_moved" in summary[m] for m in rows)
    if objplace:
        lines.append(
            "ObjPlace: distractors moved (objects other than the target moved > 1 cm, per episode) and route "
            "blocked (% of episodes whose object has no free path to its target at the end)."
        )
    lines += [
        "",
        "| method | runs × episodes | SR mean | SR IQM | collapsed | SPL mean | FDT m | P(SR > baseline) "
        "| SR of each run | steps | pushes | disturbed | displacement m | effort eff. | INS |"
        + (" distractors moved | route blocked % |" if objplace else ""),
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|" + ("---|---|" if objplace else ""),
    ]
    for m in rows:
        s = summary[m]
        p = _pct(s["success_p_improvement"]) if "success_p_improvement" in s else "(baseline)" if m == baseline else "–"
        each = " / ".join(f"{100 * v:.0f}" for v in s["per_run_success"])
        lines.append(
            f"| {labels.get(m, m)} | {s['runs']} × {s['episodes'] // max(s['runs'], 1)} | {_pct(s['success_mean'])} "
            f"| {_pct(s['success_iqm'])} | {power.collapse_text(s.get('collapse'))} | {_pct(s['spl_mean'])} "
            f"| {s['fdt_mean']:.3f} | {p} | {each} "
            f"| {_num(s.get('steps_mean'), 1)} | {_num(s['pushes'], 1)} | {_num(s['objects_disturbed'], 2)} "
            f"| {_num(s['displacement_m'], 2)} "
            f"| {_num(s['effort_efficiency'], 2)} | {_num(s['ins'], 2)} |"
            + (
                f" {_num(s.get('distractors_moved'), 2)} | {_num(_times(s.get('route_blocked'), 100), 1)} |"
                if objplace
                else ""
            )
        )
    versions = sorted({v for s in summary.values() for v in s["code_versions"]})
    lines += [
        "",
        f"Code: {', '.join(f'`{v}`' for v in versions)}. Regenerate: `python -m report dir=results/{suite}`.",
    ]
    return "\n".join(lines) + "\n"
