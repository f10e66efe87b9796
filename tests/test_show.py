import cv2

from sim.show import main


def test_viewer_writes_a_contact_sheet(tmp_path):
    out = tmp_path / "view.png"
    assert main(["bathroom_03", "--out", str(out), "world.camera.resolution=64", "objects=3"]) == 0
    img = cv2.imread(str(out))
    assert img is not None and img.shape[1] == 4 * img.shape[0] - 4 * 24  # four square panels under titles
    assert img.std() > 20  # not a blank picture


def test_viewer_rejects_unknown_scene_with_the_choices(tmp_path, capsys):
    assert main(["kitchen_42", "--out", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err
    assert "kitchen_42" in err and "kitchen_01" in err and not (tmp_path / "x.png").exists()
