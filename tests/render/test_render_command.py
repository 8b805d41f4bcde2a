"""``cgdsl render`` and ``export(..., "x.png")``: files, exit codes, messages."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from PIL import Image

from cgdsl.cli import main

ROOT = Path(__file__).resolve().parents[2]


def _script(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "m.cg"
    p.write_text(text)
    return p


def test_render_writes_a_png_of_the_requested_size(tmp_path: Path, capsys) -> None:
    src = _script(tmp_path, 'param d = 10;\necho("d", d);\nexport(sphere(r = d), "s.stl");\n')
    out = tmp_path / "s.png"
    code = main(["render", str(src), "-o", str(out), "--size", "300x200", "-D", "d=4",
                 "--view", "front"])
    assert code == 0
    img = np.array(Image.open(out).convert("RGB"))
    assert img.shape == (200, 300, 3)
    printed = capsys.readouterr().out
    assert f"{src}:2: echo: " in printed and "4" in printed.split("echo:")[1]
    # a sphere of radius 4 seen from the front fills a disc in the middle, not the corner
    assert (img[100, 150] != img[2, 2]).any()


def test_render_sheet_and_camera(tmp_path: Path) -> None:
    src = _script(tmp_path, 'export(cube(10), "c.stl");\n')
    sheet = tmp_path / "sheet.png"
    assert main(["render", str(src), "-o", str(sheet), "--view", "sheet", "--size",
                 "100x80"]) == 0
    assert Image.open(sheet).size == (200, 160)
    cam = tmp_path / "cam.png"
    assert main(["render", str(src), "-o", str(cam), "--camera", "40,-40,30,5,5,5",
                 "--size", "120x90"]) == 0
    img = np.array(Image.open(cam).convert("RGB"))
    assert (img[45] != img[0, 0]).any()  # the cube is in the middle row


def test_usage_errors_exit_2_and_write_nothing(tmp_path: Path, capsys) -> None:
    src = _script(tmp_path, 'export(cube(10), "c.stl");\n')
    out = tmp_path / "x.png"
    for extra in (["--view", "sideways"], ["--size", "10"], ["--show", "wires"],
                  ["--antialias", "5"],
                  ["--camera", "1,2,3"], ["--camera", "1,1,1,1,1,1"],
                  ["--camera", "1e300,0,0,0,0,0"], ["--camera", "nan,0,0,0,0,0"],
                  ["--camera", "5,5,5,0,0,0,0,0,0"], ["-D", "nope"]):
        assert main(["render", str(src), "-o", str(out), *extra]) == 2, extra
    assert main(["render", str(src), "-o", str(tmp_path / "x.jpg")]) == 2
    assert not out.exists()
    err = capsys.readouterr().err
    assert "unknown view 'sideways'" in err and "unknown layer 'wires'" in err


def test_cameras_seeing_nothing_or_from_inside_still_draw(tmp_path: Path) -> None:
    src = _script(tmp_path, 'export(catmull_clark(box_cage(size = [10, 10, 10]), levels = 2),'
                            ' "s.obj");\n')
    for cam in ("100,100,100,200,200,200", "0,0,0,1,0,0", "0,0,30,0,0,0"):
        out = tmp_path / "c.png"
        assert main(["render", str(src), "-o", str(out), "--camera", cam, "--show", "all",
                     "--size", "80x60"]) == 0, cam
        assert Image.open(out).size == (80, 60)
    # looking away: only the background and the axes hint
    main(["render", str(src), "-o", str(out), "--camera", "100,100,100,200,200,200",
          "--size", "80x60"])
    img = np.array(Image.open(out).convert("RGB"))
    assert (img[:30, 40:] == img[0, 79]).all()


def test_model_error_has_its_location_and_writes_nothing(tmp_path: Path, capsys) -> None:
    src = _script(tmp_path, 'a = 1;\nexport(cube(a + bogus), "c.stl");\n')
    out = tmp_path / "x.png"
    assert main(["render", str(src), "-o", str(out)]) == 1
    assert not out.exists()
    assert f"{src}:2:" in capsys.readouterr().err


def test_nothing_to_render_is_an_error(tmp_path: Path, capsys) -> None:
    src = _script(tmp_path, 'echo(1);\n')
    assert main(["render", str(src), "-o", str(tmp_path / "x.png")]) == 1
    assert "nothing to render" in capsys.readouterr().err


def test_export_png_from_a_script(tmp_path: Path) -> None:
    src = _script(tmp_path, 'export(cube(10), "a.png", view = "top", size = [64, 48]);\n'
                            'export(cube(10), "b.png", view = ["iso", "front"], size = [64, 48],'
                            ' show = "all");\n')
    assert main(["build", str(src), "-o", str(tmp_path / "out"), "-q"]) == 0
    a = Image.open(io.BytesIO((tmp_path / "out" / "a.png").read_bytes()))
    b = Image.open(tmp_path / "out" / "b.png")
    assert a.size == (64, 48) and b.size == (128, 48)


def test_export_png_bad_options(tmp_path: Path, capsys) -> None:
    src = _script(tmp_path, 'export(cube(10), "a.png", view = "nowhere");\n')
    assert main(["build", str(src), "-o", str(tmp_path / "out")]) == 1
    assert "unknown view" in capsys.readouterr().err
    src = _script(tmp_path, 'export(cube(10), "a.png", colour = 1);\n')
    assert main(["build", str(src), "-o", str(tmp_path / "out")]) == 1
    assert "unknown option 'colour'" in capsys.readouterr().err


def test_pictures_beyond_the_pixel_budget_are_refused(tmp_path: Path, capsys) -> None:
    src = _script(tmp_path, 'export(cube(1), "a.png", size = [4096, 4096], antialias = 2);\n')
    assert main(["build", str(src), "-o", str(tmp_path / "out")]) == 1
    assert "more than the limit" in capsys.readouterr().err
    assert not (tmp_path / "out" / "a.png").exists()
    src = _script(tmp_path, 'export(cube(1), "c.stl");\n')
    assert main(["render", str(src), "-o", str(tmp_path / "x.png"), "--size", "8192x8192"]) == 2
    assert main(["render", str(src), "-o", str(tmp_path / "x.png"), "--size", "4000x4000",
                 "--view", "sheet"]) == 2
    assert not (tmp_path / "x.png").exists()
