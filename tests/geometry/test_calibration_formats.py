"""The calibration formats of the common multi-view tools, read against OpenCV.

Each reader is checked on a file written here by hand from the format's documented layout (none
of the tools' own libraries installs beside the project); the 3D points projected through the
cameras read must equal ``cv2.projectPoints`` on the numbers written into the file, with the
file's unit converted to mm. Each format also survives a write / read round trip, and the
detection, unit handling, errors and the summary are checked.
"""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
import torch

from mvgformer.geometry import CalibrationError, load_rig
from mvgformer.geometry.calibration import (
    FORMATS,
    axes_meeting_point,
    calibration_summary,
    detect_format,
    read_calibration,
    write_calibration,
)

# Two cameras, as numbers written into the files: K, (k1, k2, p1, p2, k3), Rodrigues vector and
# translation in mm (world to camera), image size.
CAMS = [
    dict(
        name="left",
        K=[[1100.0, 0.0, 950.0], [0.0, 1105.0, 530.0], [0.0, 0.0, 1.0]],
        dist=[-0.21, 0.12, 0.0006, -0.0004, -0.02],
        rvec=[1.9, 0.35, -0.42],
        t=[-150.0, 900.0, 4200.0],
        size=(1920, 1080),
    ),
    dict(
        name="right",
        K=[[800.0, 0.0, 640.0], [0.0, 800.0, 360.0], [0.0, 0.0, 1.0]],
        dist=[0.05, -0.01, 0.0, 0.0, 0.0],
        rvec=[1.7, -0.6, 0.55],
        t=[300.0, 1000.0, 3900.0],
        size=(1280, 720),
    ),
]
POINTS = np.array([[0.0, 0.0, 900.0], [350.0, -420.0, 1500.0], [-600.0, 250.0, 100.0], [120.0, 80.0, 1750.0]])


def opencv_projection(cam: dict) -> np.ndarray:
    uv, _ = cv2.projectPoints(
        POINTS, np.array(cam["rvec"]), np.array(cam["t"]), np.array(cam["K"]), np.array(cam["dist"])
    )
    return uv.reshape(-1, 2)


def check_against_opencv(cameras, specs=CAMS, atol=1e-6):
    assert [c.name for c in cameras] == [s["name"] for s in specs]
    for cam, spec in zip(cameras, specs):
        assert cam.image_size == spec["size"]
        uv, depth = cam.project(torch.from_numpy(POINTS))
        assert (depth > 0).all()
        np.testing.assert_allclose(uv.numpy(), opencv_projection(spec), atol=atol)


def rotation(spec) -> np.ndarray:
    return cv2.Rodrigues(np.array(spec["rvec"]))[0]


def mat_yaml(rows, cols, values) -> str:
    data = ", ".join(repr(float(v)) for v in np.asarray(values).reshape(-1))
    return f"!!opencv-matrix\n   rows: {rows}\n   cols: {cols}\n   dt: d\n   data: [ {data} ]"


# ----------------------------------------------------------------------------- anipose
def anipose_text(units_line: str = "", scale: float = 1.0) -> str:
    blocks = []
    for i, c in enumerate(CAMS):
        blocks.append(f"""[cam_{i}]
name = "{c["name"]}"
size = [ {c["size"][0]}, {c["size"][1]},]
matrix = [ {", ".join(str(r) for r in c["K"])},]
distortions = [ {", ".join(map(str, c["dist"]))},]
rotation = [ {", ".join(map(str, c["rvec"]))},]
translation = [ {", ".join(str(v / scale) for v in c["t"])},]
""")
    return "\n".join(blocks) + f"\n[metadata]\nadjusted = false\nerror = 0.31\n{units_line}\n"


def test_anipose_toml_matches_opencv(tmp_path):
    path = tmp_path / "calibration.toml"
    path.write_text(anipose_text())
    assert detect_format(path) == "anipose"
    check_against_opencv(read_calibration(path))


def test_anipose_tables_are_read_in_aniposelib_order_names_sorted_as_text(tmp_path):
    # aniposelib's CameraGroup.load sorts the table names as text: cam_0, cam_1, cam_10, cam_2, ...
    blocks = anipose_text().split("\n[metadata]")[0].split("\n\n")
    left, right = blocks[0], blocks[1].replace("[cam_1]", "[cam_10]")
    third = blocks[0].replace("[cam_0]", "[cam_2]").replace('name = "left"', 'name = "third"')
    path = tmp_path / "calibration.toml"
    path.write_text("\n\n".join([third, right, left]) + "\n")
    assert [c.name for c in read_calibration(path)] == ["left", "right", "third"]


def test_anipose_units_from_the_metadata_or_the_caller(tmp_path):
    metres = tmp_path / "m.toml"
    metres.write_text(anipose_text('units = "m"', scale=1000.0))
    check_against_opencv(read_calibration(metres), atol=1e-5)
    plain = tmp_path / "plain_m.toml"
    plain.write_text(anipose_text("", scale=1000.0))
    check_against_opencv(read_calibration(plain, units="m"), atol=1e-5)
    assert np.allclose(read_calibration(plain)[0].t, np.array(CAMS[0]["t"]) / 1000.0)  # default: mm
    with pytest.raises(CalibrationError, match="unknown units 'inch'"):
        read_calibration(plain, units="inch")


def test_anipose_errors_name_the_camera_and_field(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(anipose_text().replace("rotation = [ 1.7, -0.6, 0.55,]\n", ""))
    with pytest.raises(CalibrationError, match=r"bad.toml: camera 'right': missing field 'rotation'"):
        read_calibration(path)
    path.write_text(anipose_text().replace('name = "left"', 'name = "left"\nfisheye = true'))
    with pytest.raises(CalibrationError, match="camera 'left': fisheye"):
        read_calibration(path)
    path.write_text("[cam_0\nname=")
    with pytest.raises(CalibrationError, match="not valid TOML"):
        read_calibration(path)


# ----------------------------------------------------------------------------- EasyMocap
def write_easymocap(folder, with_size=True, rot_for_first=True, dist_key="dist", rot_override=None):
    """intri.yml / extri.yml as EasyMocap writes them (names list, !!opencv-matrix, T in metres);
    ``dist_key`` None leaves the distortion out, ``rot_override`` writes that Rot_ matrix instead."""
    folder.mkdir(parents=True, exist_ok=True)
    intri = ["%YAML:1.0", "---", "names:"] + [f'  - "{c["name"]}"' for c in CAMS]
    extri = ["%YAML:1.0", "---", "names:"] + [f'  - "{c["name"]}"' for c in CAMS]
    for i, c in enumerate(CAMS):
        intri.append(f"K_{c['name']}: {mat_yaml(3, 3, c['K'])}")
        if dist_key:
            intri.append(f"{dist_key}_{c['name']}: {mat_yaml(1, 5, c['dist'])}")
        if with_size:
            intri += [f"H_{c['name']}: {c['size'][1]}", f"W_{c['name']}: {c['size'][0]}"]
        extri.append(f"R_{c['name']}: {mat_yaml(3, 1, c['rvec'])}")
        if rot_for_first or i > 0:
            rot = rotation(c) if rot_override is None else rot_override
            extri.append(f"Rot_{c['name']}: {mat_yaml(3, 3, rot)}")
        extri.append(f"T_{c['name']}: {mat_yaml(3, 1, np.array(c['t']) / 1000.0)}")
    (folder / "intri.yml").write_text("\n".join(intri) + "\n")
    (folder / "extri.yml").write_text("\n".join(extri) + "\n")


def test_easymocap_yml_matches_opencv_with_t_in_metres(tmp_path):
    write_easymocap(tmp_path / "calib", rot_for_first=False)  # the first camera has only the Rodrigues R_
    for path in (tmp_path / "calib", tmp_path / "calib" / "intri.yml", tmp_path / "calib" / "extri.yml"):
        assert detect_format(path) == "easymocap"
        check_against_opencv(read_calibration(path), atol=1e-5)


def test_easymocap_without_image_size_needs_it_from_the_caller(tmp_path):
    write_easymocap(tmp_path / "calib", with_size=False)
    with pytest.raises(CalibrationError, match=r"intri.yml: camera 'left': no image size \(fields 'W_left'"):
        read_calibration(tmp_path / "calib")
    cams = read_calibration(tmp_path / "calib", image_size=(1920, 1080))
    assert [c.image_size for c in cams] == [(1920, 1080), (1920, 1080)]
    (tmp_path / "calib" / "extri.yml").unlink()
    with pytest.raises(CalibrationError, match="extri.yml: EasyMocap calibration file not found"):
        read_calibration(tmp_path / "calib" / "intri.yml")


def test_easymocap_reads_d_keys_and_prefers_the_rodrigues_r_as_easymocap_does(tmp_path):
    # D_<name>: the distortion key EasyMocap's reader falls back to
    write_easymocap(tmp_path / "d", dist_key="D")
    check_against_opencv(read_calibration(tmp_path / "d"), atol=1e-5)
    # R_ and a contradicting Rot_: EasyMocap reads R_ (the Rodrigues vector)
    write_easymocap(tmp_path / "r", rot_override=np.eye(3))
    check_against_opencv(read_calibration(tmp_path / "r"), atol=1e-5)


def test_easymocap_without_distortion_is_an_error_naming_the_field(tmp_path):
    write_easymocap(tmp_path / "calib", dist_key=None)
    with pytest.raises(CalibrationError, match=r"intri.yml: camera 'left': missing field 'dist_left' \(or 'D_left'\)"):
        read_calibration(tmp_path / "calib")


# ----------------------------------------------------------------------------- XRPrimer
def xrprimer_entry(c, world2cam=True, cls="FisheyeCameraParameter"):
    R, t = rotation(c), np.array(c["t"]) / 1000.0
    if not world2cam:
        R, t = R.T, -R.T @ t
    K = np.array(c["K"])
    k1, k2, p1, p2, k3 = c["dist"]
    return {
        "class_name": cls,
        "name": c["name"],
        "width": c["size"][0],
        "height": c["size"][1],
        "intrinsic": [[K[0, 0], 0, K[0, 2], 0], [0, K[1, 1], K[1, 2], 0], [0, 0, 0, 1], [0, 0, 1, 0]],
        "extrinsic_r": R.tolist(),
        "extrinsic_t": t.tolist(),
        "world2cam": world2cam,
        "convention": "opencv",
        "k1": k1,
        "k2": k2,
        "k3": k3,
        "k4": 0.0,
        "k5": 0.0,
        "k6": 0.0,
        "p1": p1,
        "p2": p2,
    }


def test_xrprimer_json_matches_opencv_folder_and_list(tmp_path):
    folder = tmp_path / "cams"
    folder.mkdir()
    entries = [xrprimer_entry(CAMS[0]), xrprimer_entry(CAMS[1], world2cam=False)]  # the second is camera-to-world
    for i, e in enumerate(entries):
        (folder / f"fisheye_param_{i:02d}.json").write_text(json.dumps(e))
    assert detect_format(folder) == "xrprimer"
    check_against_opencv(read_calibration(folder), atol=1e-5)
    listed = tmp_path / "cams.json"
    listed.write_text(json.dumps(entries))
    assert detect_format(listed) == "xrprimer"
    check_against_opencv(read_calibration(listed), atol=1e-5)


def test_xrprimer_unsupported_models_are_errors(tmp_path):
    path = tmp_path / "cam.json"
    path.write_text(json.dumps({**xrprimer_entry(CAMS[0]), "k4": 0.01}))
    with pytest.raises(CalibrationError, match=r"cam.json: camera 'left': .*rational model"):
        read_calibration(path)
    path.write_text(json.dumps({**xrprimer_entry(CAMS[0]), "convention": "opengl"}))
    with pytest.raises(CalibrationError, match="field 'convention' is 'opengl'"):
        read_calibration(path)
    path.write_text(json.dumps({k: v for k, v in xrprimer_entry(CAMS[0]).items() if k != "extrinsic_t"}))
    with pytest.raises(CalibrationError, match="camera 'left': missing field 'extrinsic_t'"):
        read_calibration(path)


# ----------------------------------------------------------------------------- plain OpenCV
def test_opencv_yaml_matches_opencv_with_rodrigues_or_matrix(tmp_path):
    lines = ["%YAML:1.0", "---", "units: cm", f"num_cameras: {len(CAMS)}"]
    for i, c in enumerate(CAMS):
        rot = mat_yaml(3, 1, c["rvec"]) if i == 0 else mat_yaml(3, 3, rotation(c))
        lines += [
            f"camera_{i}:",
            f'   name: "{c["name"]}"',
            f"   image_width: {c['size'][0]}",
            f"   image_height: {c['size'][1]}",
            "   camera_matrix: " + mat_yaml(3, 3, c["K"]).replace("\n", "\n   "),
            "   distortion_coefficients: " + mat_yaml(1, 5, c["dist"]).replace("\n", "\n   "),
            "   rotation: " + rot.replace("\n", "\n   "),
            "   translation: " + mat_yaml(3, 1, np.array(c["t"]) / 10.0).replace("\n", "\n   "),
        ]
    path = tmp_path / "rig.yml"
    path.write_text("\n".join(lines) + "\n")
    assert detect_format(path) == "opencv"
    check_against_opencv(read_calibration(path), atol=1e-5)
    path.write_text("\n".join(lines).replace("num_cameras: 2", "num_cameras: 3") + "\n")
    with pytest.raises(CalibrationError, match="'num_cameras' is 3 but there is no map 'camera_2'"):
        read_calibration(path)
    path.write_text("\n".join(line for line in lines if "distortion_coefficients" not in line) + "\n")
    with pytest.raises(CalibrationError, match="camera 'left': missing field 'distortion_coefficients'"):
        read_calibration(path)


# ----------------------------------------------------------------------------- every format
@pytest.mark.parametrize(
    "fmt,name",
    [
        ("anipose", "rig.toml"),
        ("easymocap", "emc"),
        ("xrprimer", "xr"),
        ("xrprimer", "xr.json"),
        ("opencv", "rig.yml"),
        ("panoptic", "p.json"),
        ("shelf_campus", "s.json"),
    ],
)
def test_round_trip_of_the_packaged_cameras(tmp_path, fmt, name):
    cameras = list(load_rig("panoptic").cameras[:4])
    written = write_calibration(cameras, tmp_path / name, fmt)
    assert detect_format(written) == fmt
    back = read_calibration(written, image_size=(1920, 1080))
    assert len(back) == len(cameras)
    for a, b in zip(cameras, back):
        if fmt != "shelf_campus":  # Shelf / Campus names cameras by position
            assert a.name == b.name
        assert a.image_size == b.image_size
        for key in ("K", "R", "dist"):
            np.testing.assert_allclose(getattr(b, key), getattr(a, key), atol=1e-9)
        np.testing.assert_allclose(b.t, a.t, atol=1e-6)


def test_units_are_explicit_where_the_format_fixes_them(tmp_path):
    cameras = list(load_rig("panoptic").cameras[:2])
    written = write_calibration(cameras, tmp_path / "m.toml", "anipose", units="m")
    assert 'units = "m"' in written.read_text()
    np.testing.assert_allclose(read_calibration(written)[1].t, cameras[1].t, atol=1e-6)
    with pytest.raises(CalibrationError, match="the panoptic format stores cm"):
        write_calibration(cameras, tmp_path / "p.json", "panoptic", units="m")
    with pytest.raises(CalibrationError, match="unknown calibration format 'colmap'"):
        write_calibration(cameras, tmp_path / "x", "colmap")
    assert set(FORMATS) == {"panoptic", "shelf_campus", "anipose", "easymocap", "xrprimer", "opencv"}


def test_detection_errors_say_what_is_expected(tmp_path):
    odd = tmp_path / "cams.json"
    odd.write_text(json.dumps({"foo": 1}))
    with pytest.raises(CalibrationError, match="cannot tell the calibration format"):
        read_calibration(odd)
    with pytest.raises(CalibrationError, match="unknown calibration file type '.txt'"):
        (tmp_path / "c.txt").write_text("x")
        read_calibration(tmp_path / "c.txt")
    (tmp_path / "empty").mkdir()
    with pytest.raises(CalibrationError, match="found neither"):
        read_calibration(tmp_path / "empty")


def look_at(centre, target, name):
    """An OpenCV camera at ``centre`` looking at ``target`` (world z up)."""
    from mvgformer.geometry import Camera

    z = np.asarray(target, float) - centre
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return Camera(
        name=name,
        K=np.array([[1000.0, 0, 640], [0, 1000.0, 360], [0, 0, 1]]),
        R=R,
        t=-R @ centre,
        width=1280,
        height=720,
    )


def test_the_summary_finds_the_point_all_cameras_look_at():
    target = np.array([100.0, 200.0, 900.0])
    cams = [
        look_at(np.array(c), target, f"c{i}")
        for i, c in enumerate([(4000.0, 0.0, 2500.0), (-3000.0, 2500.0, 2000.0), (500.0, -4500.0, 3000.0)])
    ]
    np.testing.assert_allclose(axes_meeting_point(cams), target, atol=1e-6)
    text = calibration_summary(cams, "rig")
    assert "3 cameras" in text and "(100.0, 200.0, 900.0) mm" in text and "1280x720" in text
    assert "  4000.0       0.0    2500.0" in text  # the first camera's centre


def test_the_package_imports_without_tomllib_and_says_what_reading_toml_needs(tmp_path):
    """Python 3.10 has no tomllib: the package must still import, and reading an anipose file
    without tomli installed is an error that says so (run in a fresh interpreter that hides both)."""
    import subprocess
    import sys

    path = tmp_path / "calibration.toml"
    path.write_text(anipose_text())
    code = (
        "import sys; sys.modules['tomllib'] = None; sys.modules['tomli'] = None\n"
        "import mvgformer, mvgformer.geometry as g\n"
        "try:\n"
        f"    g.read_calibration({str(path)!r})\n"
        "except g.CalibrationError as e:\n"
        "    print('ERROR', e)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "ERROR" in result.stdout and "needs Python 3.11+ or the tomli package" in result.stdout


# ----------------------------------------------------------------------------- one home per format
def _local_imports(module) -> set:
    """The project modules ``module`` imports (absolute names), read from its source."""
    import ast
    import inspect

    tree = ast.parse(inspect.getsource(module))
    package = module.__name__.rsplit(".", 1)[0] if not hasattr(module, "__path__") else module.__name__
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
            out |= {f"{base}.{node.module}"} if node.module else {f"{base}.{a.name}" for a in node.names}
    return out


def test_each_format_is_one_module_holding_its_reader_and_writer_and_needing_no_other_format():
    import sys

    from mvgformer.geometry import formats

    shared = {"mvgformer.geometry.formats.common", "mvgformer.geometry.formats.filestorage"}
    format_modules = {sys.modules[f.read.__module__] for f in formats.TABLE}
    assert [f.name for f in formats.TABLE] == list(FORMATS)
    assert len(format_modules) == len(FORMATS)  # one module per format
    for fmt in formats.TABLE:
        module = sys.modules[fmt.read.__module__]
        assert module.__name__ == f"mvgformer.geometry.formats.{fmt.name}"
        assert fmt.write.__module__ == module.__name__  # reader and writer in one home
        assert _local_imports(module) <= shared | {"mvgformer.geometry.camera"}, module.__name__
    for name in shared:  # the shared checks know no format
        assert not _local_imports(sys.modules[name]) & {m.__name__ for m in format_modules}


def test_reading_a_format_runs_code_of_that_format_alone(tmp_path):
    """A profile of one read: of the format modules, only the format's own runs (the shared checks
    and the table aside); before, reading anipose alternated 24 times between two files that each
    held formats (calibration_formats.py, calibration_io.py)."""
    import sys

    from mvgformer.geometry import formats

    cameras = list(load_rig("panoptic").cameras[:2])
    files = {f.name: sys.modules[f.read.__module__].__file__ for f in formats.TABLE}
    names = {"panoptic": "c.json", "shelf_campus": "c.json", "anipose": "c.toml", "opencv": "c.yml"}
    for fmt in FORMATS:
        written = write_calibration(cameras, tmp_path / fmt / names.get(fmt, "folder"), fmt)
        ran = set()

        def profile(frame, event, arg):
            if event == "call" and frame.f_code.co_filename in files.values():
                ran.add(frame.f_code.co_filename)

        sys.setprofile(profile)
        try:
            read_calibration(written, fmt, image_size=(1920, 1080))
        finally:
            sys.setprofile(None)
        assert ran == {files[fmt]}, (fmt, ran)


def test_anipose_writer_keeps_the_order_of_more_than_ten_cameras(tmp_path):
    """aniposelib (and our reader) sort the table names as text: cam_10 would come before cam_2.
    The writer pads the numbers (cam_00 ... cam_11), so the cameras come back in their order."""
    cameras = list(load_rig("panoptic").cameras[:12])
    written = write_calibration(cameras, tmp_path / "twelve.toml", "anipose")
    assert [c.name for c in read_calibration(written)] == [c.name for c in cameras]
    assert "[cam_00]" in written.read_text() and "[cam_11]" in written.read_text()
    few = write_calibration(cameras[:10], tmp_path / "ten.toml", "anipose")  # ten or fewer: as aniposelib writes
    assert "[cam_0]" in few.read_text() and "[cam_9]" in few.read_text()
