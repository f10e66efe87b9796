"""What the per-update gradient diagnostics of a suite's runs say, per method: one table.

Each record's curve holds rl.train's diagnostics (rl.run_log.DIAGNOSTICS): each loss term's gradient
norm on the shared encoder and on the engine (measured on one minibatch, before the clip), their
cosine on the encoder, the clip factor of the summed gradient, the share of Adam steps that epsilon
dominates, the share of transitions that see an object, the value function's explained variance.
A run's figure is its mean over the updates where the column was logged; a method's is the mean
over its runs. Where the NIE's gradient reaches the encoder next to PPO's, the table says how the
two compare: their ratio and their cosine.
"""

from __future__ import annotations

import numpy as np

# (column in the records' curves, heading, digits)
COLUMNS = (
    ("ppo_grad_encoder", "PPO grad, encoder", 3),
    ("nie_grad_encoder", "α·L_NIE grad, encoder", 3),
    ("grad_cosine_encoder", "cosine on encoder", 2),
    ("ppo_grad_engine", "PPO grad, engine", 3),
    ("nie_grad_engine", "α·L_NIE grad, engine", 3),
    ("clip_factor", "clip factor", 2),
    ("clipped", "updates clipped %", 0),
    ("adam_eps_share", "Adam ε share", 2),
    ("object_share", "object share", 2),
    ("explained_variance", "explained variance", 2),
)


def run_diagnostics(curve: list[dict]) -> dict[str, float | None]:
    """One run's mean of each diagnostic over the updates that logged it (None: never logged)."""
    out = {}
    for key, _, _ in COLUMNS:
        source = "clip_factor" if key == "clipped" else key
        values = [row[source] for row in curve if row.get(source) is not None]
        if key == "clipped":
            values = [100.0 * (v < 1.0) for v in values]
        out[key] = float(np.mean(values)) if values else None
    return out


def summarise_diagnostics(records: dict[str, list[dict]]) -> dict[str, dict]:
    """{method: {column: mean over runs (None where no run logged it), "runs": n}} for the methods
    whose records hold diagnostics."""
    out = {}
    for method, runs in records.items():
        per_run = [run_diagnostics(r.get("curve") or []) for r in runs]
        means = {}
        for key, _, _ in COLUMNS:
            values = [d[key] for d in per_run if d[key] is not None]
            means[key] = float(np.mean(values)) if values else None
        if any(v is not None for v in means.values()):
            out[method] = means | {"runs": len(runs)}
    return out


def markdown_diagnostics(summary: dict[str, dict], labels: dict[str, str]) -> str:
    rows = [m for m in labels if m in summary] + [m for m in summary if m not in labels]
    lines = [
        "Training diagnostics (rl.train, per update): each method's mean over its runs of each run's mean",
        "over its updates. Gradient norms on one minibatch, before the clip; the clip factor scales the",
        "summed gradient to norm 0.5 (1: not clipped); Adam ε share: parameters whose step ε dominates;",
        "object share: transitions that see an object. – : not logged for that method.",
        "",
        "| method | runs | " + " | ".join(heading for _, heading, _ in COLUMNS) + " |",
        "|---|---|" + "---|" * len(COLUMNS),
    ]
    for m in rows:
        s = summary[m]
        cells = ["–" if s[k] is None else f"{s[k]:.{digits}f}" for k, _, digits in COLUMNS]
        lines.append(f"| {labels.get(m, m)} | {s['runs']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
