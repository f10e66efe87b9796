"""The report layer: committed records into tables with intervals, verdicts, figures and README parts.

``python -m report dir=results/<suite>`` (settings and main: :mod:`report.command`). Modules: ``results`` (records,
bootstrap intervals, probabilities of improvement, the tables' markdown), ``ladder`` (a budget
ladder's rungs and its sample-efficiency figure), ``diagnostics`` (the per-update gradient
diagnostics per method), ``tables`` (a suite's README.md, summary.json and figures; the paper's table
of evaluated runs). It reads what ``rl`` writes and imports ``rl``; nothing below imports it.
"""
