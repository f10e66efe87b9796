"""How much evidence a verdict holds and would need: seeds for 80 % power, collapse rates, per-run
intervals, and the exploratory / confirmatory label.

- **Seeds needed** (:func:`seeds_needed`): per comparison, the runs a side at which the observed
  probability of improvement P, with the spread its bootstrap interval shows, would give a 95 %
  interval clear of 0.5 four times in five (80 % power). The interval's half-width, read as 1.96
  standard errors, is taken to shrink as sqrt(1/n_x + 1/n_y) (the bootstrap resamples runs), so
  n a side = 2 (z_0.975 + z_0.80)^2 se^2 / ((P - 0.5)^2 (1/n_x + 1/n_y)). It assumes the effect and
  the spread stay as observed: a planning figure, not a promise. Beside it, the classic figure for a
  difference in mean SR (:func:`seeds_needed_mean`, the runs' SRs' variances, normal approximation),
  which a collapsed run inflates where P does not.
- **Collapse rate** (:func:`collapse_rate`): the runs whose SR is below half the method's median SR,
  with the exact (Clopper-Pearson) 95 % interval of that rate: how often a seed fails outright.
- **Each run's SR** with its 95 % Wilson interval over its test episodes (:func:`wilson`).
- **Evidence** (:func:`evidence`): a verdict with fewer than :data:`CONFIRMATORY_RUNS` runs on
  either side is exploratory; with at least that many on both, confirmatory.
"""

from __future__ import annotations

import math

import numpy as np

Z_95 = 1.959963984540054  # two-sided 95 %
Z_POWER = 0.8416212335729143  # 80 % power (one-sided)
CONFIRMATORY_RUNS = 10  # runs a side from which a verdict is confirmatory
FEWEST_RUNS = 3  # the fewest runs a side the tables give a verdict on (report.results.MIN_RUNS_FOR_VERDICT)
MOST_SEEDS_SHOWN = 999  # beyond this a table says "> 999": no practical grid resolves it


def seeds_needed(p: float, low: float, high: float, n_x: int, n_y: int) -> int | None:
    """Runs a side for a 95 % interval of P clear of 0.5 at 80 % power, from the observed P, its 95 %
    interval [low, high] and the runs it came from; None where P is 0.5 (no effect to resolve)."""
    effect = abs(p - 0.5)
    if effect < 1e-9:
        return None
    se = (high - low) / (2 * Z_95)
    if se <= 0:  # every resample gave one value: resolved with the fewest runs a verdict takes
        return FEWEST_RUNS
    n = 2 * ((Z_95 + Z_POWER) * se) ** 2 / (effect**2 * (1 / n_x + 1 / n_y))
    return max(FEWEST_RUNS, math.ceil(n - 1e-9))


def seeds_needed_mean(x: list[float], y: list[float]) -> int | None:
    """Runs a side for a 95 % two-sided test of the difference in mean SR at 80 % power, from the runs'
    SRs (normal approximation with each side's variance); None without a difference or a spread."""
    if len(x) < 2 or len(y) < 2:
        return None
    delta = abs(float(np.mean(x)) - float(np.mean(y)))
    variance = float(np.var(x, ddof=1)) + float(np.var(y, ddof=1))
    if delta < 1e-9:
        return None
    if variance <= 0:
        return FEWEST_RUNS
    return max(FEWEST_RUNS, math.ceil((Z_95 + Z_POWER) ** 2 * variance / delta**2 - 1e-9))


def clopper_pearson(k: int, n: int) -> tuple[float, float, float]:
    """The rate k/n with its exact two-sided 95 % interval."""
    from scipy.stats import beta

    low = 0.0 if k == 0 else float(beta.ppf(0.025, k, n - k + 1))
    high = 1.0 if k == n else float(beta.ppf(0.975, k + 1, n - k))
    return k / n, low, high


def wilson(k: float, n: int) -> tuple[float, float, float]:
    """A success rate k/n with its 95 % Wilson score interval."""
    p = k / n
    centre = (p + Z_95**2 / (2 * n)) / (1 + Z_95**2 / n)
    half = Z_95 * math.sqrt(p * (1 - p) / n + Z_95**2 / (4 * n * n)) / (1 + Z_95**2 / n)
    return p, max(0.0, centre - half), min(1.0, centre + half)


def collapse_rate(per_run: list[float]) -> dict:
    """The runs below half the method's median SR: how many, of how many, the rate with its exact
    95 % interval, and the threshold (a method whose median is 0 collapses nowhere: nothing is below 0)."""
    threshold = float(np.median(per_run)) / 2
    k = sum(v < threshold for v in per_run)
    rate = clopper_pearson(int(k), len(per_run))
    return {"collapsed": int(k), "runs": len(per_run), "rate": rate, "below": threshold}


def evidence(n_x: int, n_y: int) -> str:
    return "confirmatory" if min(n_x, n_y) >= CONFIRMATORY_RUNS else "exploratory"


def per_run(records: list[dict]) -> dict:
    """Per run of one method, in the records' order: its seed, test episodes and SR's Wilson interval."""
    out = {"per_run_seed": [], "per_run_episodes": [], "per_run_success_wilson": []}
    for r in records:
        successes = sum(float(e["success"]) for e in r["episodes"])
        out["per_run_seed"].append(r.get("seed"))
        out["per_run_episodes"].append(len(r["episodes"]))
        out["per_run_success_wilson"].append(wilson(successes, len(r["episodes"])))
    return out


def comparison_power(row: dict, per_run_success: dict[str, list[float]], runs: tuple[int, int]) -> dict:
    """The evidence fields of one comparison (``report.results.summarise_comparisons``' row)."""
    out = {"evidence": evidence(*runs)}
    for metric in ("success", "spl"):
        p, low, high = row[f"{metric}_p_improvement"]
        enough = min(runs) >= FEWEST_RUNS
        out[f"{metric}_seeds_needed"] = seeds_needed(p, low, high, *runs) if enough else None
    x, y = per_run_success[row["method"]], per_run_success[row["versus"]]
    out["success_seeds_needed_mean"] = seeds_needed_mean(x, y) if min(runs) >= FEWEST_RUNS else None
    return out


def seeds_text(n: int | None) -> str:
    if n is None:
        return "–"
    return f"> {MOST_SEEDS_SHOWN}" if n > MOST_SEEDS_SHOWN else str(n)


def collapse_text(collapse: dict | None) -> str:
    """``1/5: 20 % [0.5, 71.6]``: collapsed runs, of runs, the rate in % with its exact interval."""
    if not collapse:
        return "–"
    rate, low, high = collapse["rate"]
    return f"{collapse['collapsed']}/{collapse['runs']}: {100 * rate:.0f} % [{100 * low:.1f}, {100 * high:.1f}]"


def markdown_runs(summary: dict, labels: dict[str, str]) -> str:
    """The per-run table: each run's test SR with its 95 % Wilson interval over its episodes."""
    rows = [m for m in labels if m in summary] + [m for m in summary if m not in labels]
    lines = [
        "Each run: its test SR in % with the 95 % Wilson interval over its own test episodes (how well",
        "that many episodes pin one run's rate; the spread between runs is the tables' intervals above).",
        "Collapsed: below half its method's median SR.",
        "",
        "| method | seed | episodes | SR % [Wilson 95 %] | collapsed |",
        "|---|---|---|---|---|",
    ]
    for m in rows:
        s = summary[m]
        if "per_run_success_wilson" not in s:
            continue
        below = s.get("collapse", {}).get("below", -1.0)
        for seed, n, (p, low, high), sr in zip(
            s["per_run_seed"], s["per_run_episodes"], s["per_run_success_wilson"], s["per_run_success"]
        ):
            lines.append(
                f"| {labels.get(m, m)} | {seed} | {n} | {100 * p:.1f} [{100 * low:.1f}, {100 * high:.1f}] "
                f"| {'yes' if sr < below else ''} |"
            )
    return "\n".join(lines) + "\n"
