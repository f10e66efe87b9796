"""``python -m report dir=results/<suite>`` (a suite's records) or ``runs=[...]`` (evaluated runs).

Settings: :class:`report.command.ReportConfig` (docs/settings.md).
"""

from cli import run_main
from report.command import main

run_main(main)
