"""docs/settings.md is what docs/make_settings.py makes of the dataclasses now."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_settings_reference_is_current():
    done = subprocess.run(
        [sys.executable, "docs/make_settings.py", "--check"], cwd=ROOT, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr


def test_the_reference_names_every_setting_with_its_comment():
    text = (ROOT / "docs" / "settings.md").read_text()
    assert "| `ppo.lr_horizon` | `None` | env steps over which lr decays to 0;" in text
    assert "| `model.nie_detach_summary` | `False` | the engine's summary enters the GRU detached" in text
    assert "| `world.camera.fov_deg` | `90.0` |" in text and "## `python -m rl.suite`" in text
