import cv2
import pytest

from cli import run_main
from sim.show import main


def test_viewer_writes_a_contact_sheet(tmp_path):
    out = tmp_path / "view.png"
    assert main(["scene=bathroom_03", f"out={out}", "world.camera.resolution=64", "objects=3"]) == 0
    img = cv2.imread(str(out))
    assert img is not None and img.shape[1] == 4 * img.shape[0] - 4 * 24  # four square panels under titles
    assert img.std() > 20  # not a blank picture


def test_viewer_says_when_fewer_objects_fit_than_asked(tmp_path, capsys):
    assert main(["scene=bathroom_02", f"out={tmp_path / 'v.png'}", "world.camera.resolution=64", "objects=40"]) == 0
    out = capsys.readouterr().out
    assert "40 asked: the rest found no free floor" in out and "bathroom_02" in out


@pytest.mark.parametrize(
    "args, expected",
    [
        (["scene=kitchen_42"], ["kitchen_42", "kitchen_01"]),
        (["objcts=3"], ["unknown setting objcts", "objects"]),
        (["objects=abc"], ["objects", "abc", "Integer"]),  # the schema's type, before any scene loads
        (["objects=-2"], ["objects=-2", ">= 0"]),
        (["variants=[7]"], ["variants=[7]", "[1, 2, 3, 4, 5]"]),  # it spawned nothing, and said nothing
        (["seed=-1"], ["seed=-1", "0 to"]),
    ],
)
def test_viewer_rejects_bad_input_in_one_line_naming_the_choices(tmp_path, capsys, args, expected):
    with pytest.raises(SystemExit) as exit_:
        run_main(lambda: main([*args, f"out={tmp_path / 'x.png'}"]), config_name="show")
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and len(err.splitlines()) == 1 and err.startswith("error: ")
    assert all(word in err for word in expected) and not (tmp_path / "x.png").exists()


def test_viewer_refuses_the_old_grammar_giving_the_new_command(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_:
        run_main(lambda: main(["kitchen_01", "--out", str(tmp_path / "x.png")]), config_name="show")
    err = capsys.readouterr().err
    assert exit_.value.code == 2
    new = f"python -m sim.show scene=kitchen_01 out={tmp_path / 'x.png'}"
    assert err == f"error: python -m sim.show takes key=value settings only; write: {new}\n"
    assert not (tmp_path / "x.png").exists()
