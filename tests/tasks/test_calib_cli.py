"""``mvgformer-calib convert / show / align`` on real files, through the console-script entry point;
align on ceiling cameras (whose image-up cannot tell the sign) and on cameras that do not
determine up (which it refuses, asking for ``up=``)."""

from __future__ import annotations

import numpy as np
import pytest

from mvgformer.geometry import Camera, load_rig, read_calibration, write_calibration
from mvgformer.tasks.calib import main


@pytest.fixture
def panoptic_file(tmp_path):
    path = tmp_path / "calibration_x.json"
    write_calibration(list(load_rig("panoptic").cameras[:5]), path, "panoptic")
    return path


def test_convert_subsets_renames_and_changes_units(panoptic_file, tmp_path, capsys):
    out = tmp_path / "easymocap"
    assert (
        main(
            [
                "convert",
                f"in={panoptic_file}",
                f"out={out}",
                "format=easymocap",
                "cameras=00_03,00_01",
                "rename=front,side",
            ]
        )
        == 0
    )
    assert "wrote 2 cameras as easymocap" in capsys.readouterr().out
    # EasyMocap stores metres: T_front is the camera's t / 1000
    text = (out / "extri.yml").read_text()
    assert "T_front" in text and "Rot_side" in text
    back = read_calibration(out)
    source = {c.name: c for c in load_rig("panoptic").cameras}
    assert [c.name for c in back] == ["front", "side"]
    for cam, original in zip(back, ("00_03", "00_01")):
        np.testing.assert_allclose(cam.t, source[original].t, atol=1e-6)
        np.testing.assert_allclose(cam.K, source[original].K)
    toml = tmp_path / "rig.toml"  # the format from the name
    assert main(["convert", f"in={out}", f"out={toml}", "out_units=m"]) == 0
    assert 'units = "m"' in toml.read_text()
    np.testing.assert_allclose(read_calibration(toml)[0].t, source["00_03"].t, atol=1e-6)


def test_show_prints_cameras_and_the_meeting_point(panoptic_file, capsys):
    assert main(["show", f"in={panoptic_file}"]) == 0
    text = capsys.readouterr().out
    assert "5 cameras" in text and "closest point to all optical axes" in text and "00_04" in text


@pytest.mark.parametrize(
    "argv,message",
    [
        (["convert", "in=x.json"], "out=FILE is required"),
        (["show", "in=x.json", "colour=red"], "unknown key 'colour'"),
        (["move", "in=x.json"], "unknown command 'move'"),
        (["show", "in=/no/such/file.json"], "/no/such/file.json: calibration file not found"),
    ],
)
def test_bad_command_lines_exit_2_with_the_reason(argv, message, capsys):
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_ambiguous_output_names_need_a_format(panoptic_file, tmp_path, capsys):
    assert main(["convert", f"in={panoptic_file}", f"out={tmp_path / 'out.json'}"]) == 2
    assert "give format=" in capsys.readouterr().err
    assert main(["convert", f"in={panoptic_file}", f"out={tmp_path / 'out.json'}", "cameras=00_01,99_99"]) == 2
    assert "unknown camera(s) ['99_99']" in capsys.readouterr().err


def straight_down(name: str, x: float, y: float, yaw_deg: float) -> Camera:
    """A ceiling camera 3.5 m up looking straight down (z-up world), image x axis at ``yaw_deg``."""
    a = np.radians(yaw_deg)
    R = np.array([[np.cos(a), np.sin(a), 0.0], [np.sin(a), -np.cos(a), 0.0], [0.0, 0.0, -1.0]])  # rows: x, y, z
    K = np.array([[900.0, 0, 640], [0, 900.0, 360], [0, 0, 1]])
    return Camera(name, K, R, -R @ np.array([x, y, 3500.0]), np.zeros(5), 1280, 720)


def test_show_prints_the_up_estimate_with_its_uncertainty(panoptic_file, capsys):
    assert main(["show", f"in={panoptic_file}"]) == 0
    text = capsys.readouterr().out
    assert "up from the cameras' orientations: up [" in text and " deg from +z" in text and "+- " in text
    assert "WARNING" not in text


def test_ceiling_cameras_of_a_z_up_world_stay_where_they_are(tmp_path, capsys):
    """Straight-down cameras: their image-up is horizontal, so it cannot give the sign; their
    viewing directions do. Ten such rigs (image x axes 45 deg apart), each aligned: nothing turns,
    nobody ends at z = -3.5 m."""
    rng = np.random.default_rng(0)
    for k in range(10):
        cams = [straight_down(f"top{i}", *rng.uniform(-2000, 2000, 2), 45 * i + rng.uniform(-10, 10)) for i in range(4)]
        src = write_calibration(cams, tmp_path / f"ceiling{k}.toml", "anipose")
        out = tmp_path / f"aligned{k}.toml"
        assert main(["align", f"in={src}", f"out={out}"]) == 0
        assert "world turned by 0.0 deg" in capsys.readouterr().out
        heights = np.array([c.position[2] for c in read_calibration(out)])
        np.testing.assert_allclose(heights, 3500.0, atol=1e-3)


def test_a_rig_that_does_not_determine_up_is_refused_until_up_is_given(tmp_path, capsys):
    """Ceiling cameras of one orientation: up is only known to lie in the plane perpendicular to
    their common x axis. show says so with the uncertainty, align refuses naming the file and
    up=, and aligns once up is given."""
    cams = [straight_down(f"top{i}", 1000.0 * i, 0.0, 30.0) for i in range(3)]
    src = write_calibration(cams, tmp_path / "parallel.toml", "anipose")
    assert main(["show", f"in={src}"]) == 0
    shown = capsys.readouterr().out
    assert "ambiguous" in shown and "WARNING" in shown and "do not determine" in shown and "up=" in shown
    out = tmp_path / "aligned.toml"
    assert main(["align", f"in={src}", f"out={out}"]) == 2
    err = capsys.readouterr().err
    assert f"{src}: the cameras do not determine the world's up direction" in err
    assert "parallel" in err and "uncertain by" in err and "up=+z" in err
    assert not out.exists()
    assert main(["align", f"in={src}", f"out={out}", "up=+z"]) == 0
    assert "up=+z" in capsys.readouterr().out
    np.testing.assert_allclose([c.position[2] for c in read_calibration(out)], 3500.0, atol=1e-3)
