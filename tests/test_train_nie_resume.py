"""train_nie killed and resumed: metrics.csv keeps every row once, checkpoints are never torn,
and bad inputs (a damaged last.ckpt, a file for data=) are one-line errors with exit code 2."""

import csv
import json
import shutil
import sys
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

import train_nie.__main__ as cli
from cli import CONF_DIR, UsageError
from collect.config import collect_config
from collect.run import collect
from train_nie.plots import loss_curves
from training.resume import AtomicCheckpointIO, CheckpointError

RES = 40  # the smallest the CNN takes
STEPS = 16  # per episode; one train, one val and one test episode: 2 train batches of 8 per epoch


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("resume") / "ds"
    cfg = collect_config(
        ["scenes='kitchen_02,kitchen_22,kitchen_27'", "episodes_per_scene=1", f"steps_per_episode={STEPS}"]
        + [f"resolution={RES}", "format=parquet", "progress=false", f"out={out}"]
    )
    return collect(cfg)


def overrides(dataset, out: Path, epochs: int) -> list[str]:
    return [f"data={dataset}", f"out={out}", f"export={out / 'exported.pt'}", f"max_epochs={epochs}"] + [
        "batch_size=8",
        "num_workers=0",
        "plots.samples=1",
        "trainer.log_every_n_steps=1",
        "trainer.enable_progress_bar=false",
        "+trainer.enable_model_summary=false",
    ]


def train(dataset, out: Path, epochs: int) -> dict:
    with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
        cfg = compose("train_nie", overrides(dataset, out, epochs))
    return cli.train(OmegaConf.to_container(cfg, resolve=True))


def rows(out: Path) -> list[dict]:
    return list(csv.DictReader(open(out / "logs" / "metrics.csv")))


def kinds(table: list[dict]) -> list[tuple[str, int]]:
    """(train | val | test, step) of each row, in order."""
    kind = {"train/loss": "train", "val/loss": "val", "test/loss": "test"}
    return [(next(v for k, v in kind.items() if r.get(k)), int(r["step"])) for r in table]


EPOCH_1 = [("train", 0), ("train", 1), ("val", 1)]
EPOCH_2 = [("train", 2), ("train", 3), ("val", 3)]


@pytest.fixture
def stopped_run(tmp_path) -> Path:
    """A run folder with checkpoints, for tests that stop before training: any torch file will do."""
    out = tmp_path / "run"
    (out / "checkpoints").mkdir(parents=True)
    torch.save({"state_dict": {"w": torch.arange(10_000.0)}, "epoch": 0}, out / "checkpoints" / "last.ckpt")
    shutil.copy(out / "checkpoints" / "last.ckpt", out / "checkpoints" / "best.ckpt")
    return out


def test_a_resumed_run_logs_each_step_once_and_draws_the_curves_of_both_parts(dataset, tmp_path, monkeypatch):
    out = tmp_path / "run"
    train(dataset, out, 1)
    first = rows(out)
    assert kinds(first) == [*EPOCH_1, ("test", 2)]
    after_epoch_1 = (out / "checkpoints" / "last.ckpt").read_bytes()
    drawn = []  # the steps of each curve loss_curves.png is drawn with
    monkeypatch.setattr(cli, "loss_curves", lambda *args: drawn.append(loss_curves(*args)))

    train(dataset, out, 2)
    resumed = rows(out)
    # the first part's rows kept as they were, its test row (logged after the checkpoint) dropped
    assert resumed[:3] == first[:3]
    assert kinds(resumed) == [*EPOCH_1, *EPOCH_2, ("test", 4)]
    assert drawn[-1]["train/loss"] == (0, 1, 2, 3) and drawn[-1]["val/loss"] == (1, 3)

    # A kill after epoch 2 logged its rows but before its checkpoint was written: resume from epoch 1's.
    (out / "checkpoints" / "last.ckpt").write_bytes(after_epoch_1)
    stale = out / "checkpoints" / ".last.ckpt.999999999.tmp"  # a save killed half way
    stale.write_bytes(after_epoch_1[:1000])
    train(dataset, out, 2)
    assert kinds(rows(out)) == [*EPOCH_1, *EPOCH_2, ("test", 4)]
    assert drawn[-1]["train/loss"] == (0, 1, 2, 3)
    assert not stale.exists()


def test_checkpoints_are_written_beside_their_final_name_and_renamed(tmp_path, monkeypatch):
    final = tmp_path / "last.ckpt"
    final.write_bytes(b"the previous checkpoint")
    seen = []
    save = torch.save
    monkeypatch.setattr(torch, "save", lambda obj, f: (seen.append((Path(f), final.read_bytes())), save(obj, f)))
    AtomicCheckpointIO().save_checkpoint({"epoch": 3}, final)
    [(tmp, during)] = seen
    assert tmp.parent == final.parent and tmp != final and not tmp.exists()
    assert during == b"the previous checkpoint"  # untouched while the new one was written
    assert torch.load(final)["epoch"] == 3


def truncated(data: bytes) -> bytes:
    return data[: len(data) // 2]


def flipped(data: bytes) -> bytes:
    """Bytes changed inside a tensor: torch.load alone would load it without a word."""
    data = bytearray(data)
    data[len(data) // 2] ^= 0xFF
    return bytes(data)


@pytest.mark.parametrize("damage", [truncated, flipped, lambda _: b""])
def test_a_damaged_last_checkpoint_is_refused_in_one_line(dataset, stopped_run, damage):
    out = stopped_run
    last = out / "checkpoints" / "last.ckpt"
    last.write_bytes(damage(last.read_bytes()))
    with pytest.raises(CheckpointError) as err:
        train(dataset, out, 2)
    message = str(err.value)
    assert "\n" not in message and message.startswith(f"{last}: truncated or corrupt checkpoint (")
    assert f"delete the run folder {out}" in message and "copy best.ckpt over last.ckpt" in message


def run_cli(args: list[str], monkeypatch, capsys) -> tuple[int, list[str]]:
    monkeypatch.setattr(sys, "argv", ["train_nie", *args])
    with pytest.raises(SystemExit) as exit:
        cli.main()
    return exit.value.code, capsys.readouterr().err.strip().splitlines()


def test_cli_errors_are_one_line_with_exit_code_2(dataset, stopped_run, tmp_path, monkeypatch, capsys):
    out = stopped_run
    last = out / "checkpoints" / "last.ckpt"
    last.write_bytes(truncated(last.read_bytes()))
    code, err = run_cli(overrides(dataset, out, 2), monkeypatch, capsys)
    assert code == 2 and len(err) == 1 and err[0].startswith(f"error: {last}: truncated or corrupt checkpoint")
    file = dataset / "manifest.json"
    code, err = run_cli([f"data={file}", f"out={tmp_path / 'other'}"], monkeypatch, capsys)
    assert code == 2
    assert err == [f"error: {file}: not a directory; pass a dataset directory, one made by `python -m collect`"]


def test_last_ckpt_is_renewed_every_epoch_even_without_a_better_val_loss(dataset, tmp_path):
    """lr=0 keeps the weights, so no epoch after the first beats the best: last.ckpt must still move on."""
    out = tmp_path / "flat"
    with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
        cfg = compose("train_nie", [*overrides(dataset, out, 3), "lr=0.0"])
    cli.train(OmegaConf.to_container(cfg, resolve=True))
    last = torch.load(out / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=False)
    best = torch.load(out / "checkpoints" / "best.ckpt", map_location="cpu", weights_only=False)
    assert (last["epoch"], best["epoch"]) == (2, 0)


def test_a_run_folder_resumes_only_its_own_run(dataset, tmp_path):
    out = tmp_path / "run"
    train(dataset, out, 1)
    with pytest.raises(UsageError, match=r"max_epochs=0; must be an integer >= 1"):  # refused before it looks
        with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
            cfg = compose(
                "train_nie", [*overrides(dataset, out, 1)[:3], "max_epochs=0", *overrides(dataset, out, 1)[4:]]
            )
        cli.train(OmegaConf.to_container(cfg, resolve=True))
    with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
        cfg = compose("train_nie", [*overrides(dataset, out, 2), "lr=0.01", "seed=3"])
    with pytest.raises(
        UsageError, match=r"out=.* holds a run made with seed=0, not 3; lr=0.001, not 0.01: use another"
    ):
        cli.train(OmegaConf.to_container(cfg, resolve=True))
    other = tmp_path / "other_dataset"
    shutil.copytree(dataset, other)
    manifest = json.loads((other / "manifest.json").read_text())
    manifest["fingerprint"] = "f" * 64  # another dataset's (a folder of the same name elsewhere)
    (other / "manifest.json").write_text(json.dumps(manifest))
    with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
        cfg = compose("train_nie", [f"data={other}", *overrides(dataset, out, 2)[1:]])
    with pytest.raises(UsageError, match=r"export=.*exported.pt holds a NIE engine of another run \(dataset_finger"):
        cli.train(OmegaConf.to_container(cfg, resolve=True))  # the export is refused first: nothing is written
    with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
        cfg = compose("train_nie", [f"data={other}", *overrides(dataset, out, 2)[1:], "export="])
    with pytest.raises(UsageError, match=r"holds a run made with dataset .*ds \(fingerprint .*\), not .*other_dataset"):
        cli.train(OmegaConf.to_container(cfg, resolve=True))


def test_a_killed_export_leaves_no_torn_engine(dataset, tmp_path, monkeypatch):
    out = tmp_path / "run"
    train(dataset, out, 1)
    before = (out / "exported.pt").read_bytes()

    real = torch.save

    def dies_halfway(obj, path, *a, **kw):
        if ".nie.pt." not in str(path):  # Lightning's checkpoints save as usual
            return real(obj, path, *a, **kw)
        Path(path).write_bytes(b"PK\x03\x04 torn")  # what a kill leaves of the temporary
        raise KeyboardInterrupt

    monkeypatch.setattr(cli.torch, "save", dies_halfway)
    with pytest.raises(KeyboardInterrupt):
        train(dataset, out, 2)
    assert (out / "exported.pt").read_bytes() == before and not list(out.glob(".*.tmp"))
