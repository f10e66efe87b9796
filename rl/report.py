"""``python -m rl.report`` moved: the report is a layer of its own, ``python -m report`` (same settings)."""

from cli import UsageError, run_main


def main(argv=None) -> int:
    raise UsageError("python -m rl.report is now python -m report, with the same settings (dir=results/<suite>, ...)")


if __name__ == "__main__":
    run_main(main)
