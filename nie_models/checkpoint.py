"""Save and load a pretrained engine (``nie.pt``) independently of Lightning.

The file holds the NIE's config and weights and, when the engine uses the
visual feature, the visual encoder's weights and input resolution.
"""

from __future__ import annotations

from pathlib import Path

from cli import MissingInput, UsageError
from data.torch_file import load_torch_file
from nie_models.encoders import VisualEncoder
from nie_models.nie import NeuralInteractionEngine, NIEConfig

FORMAT = "pushnav-nie-1"


def load_nie(path: str | Path, map_location="cpu") -> tuple[NeuralInteractionEngine, VisualEncoder | None, dict]:
    """(engine, visual encoder or None, the file's metadata)."""
    path = Path(path)
    if not path.exists():
        raise MissingInput(f"{path}: no pretrained NIE here; train one with `python -m train_nie data=DIR`")
    blob = load_torch_file(path, "train it again with `python -m train_nie data=DIR export=PATH`", map_location)
    if not isinstance(blob, dict) or blob.get("format") != FORMAT:
        raise UsageError(
            f"{path}: not a pushnav NIE file (format {blob.get('format') if isinstance(blob, dict) else '?'})"
        )
    nie = NeuralInteractionEngine(NIEConfig(**blob["nie_config"]))
    nie.load_state_dict(blob["nie"])
    encoder = None
    if blob["encoder"] is not None:
        encoder = VisualEncoder(blob["resolution"], nie.config.visual_dim)
        encoder.load_state_dict(blob["encoder"])
    meta = {k: v for k, v in blob.items() if k not in ("nie", "encoder")}
    return nie, encoder, meta
