"""Label maps in: NIfTI and NRRD segmentations -> vessel surface -> the same plan.

The phantom is voxelised in the test (0.2 x 0.2 x 0.25 mm, a grid rotated about three
axes), saved as NIfTI and as a 3D Slicer .seg.nrrd in LPS, and planned with the
phantom's own landmarks; its target must agree with the mesh-based one.
"""

from __future__ import annotations

import nibabel as nib
import nrrd
import numpy as np
import pytest

from anatomy import MeshFileError, UnitsError, load_vessel, target_from_vessel
from anatomy.mesh import signed_volume
from anatomy.phantom import bundled_mesh_path

from .voxelize import oblique_grid, voxelize

SPACING_MM = (0.2, 0.2, 0.25)
ANGLES_DEG = (12.0, -8.0, 20.0)
VESSEL_LABEL = 3


def equal_arc(points: np.ndarray, n: int = 81) -> np.ndarray:
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    t = np.linspace(0.0, s[-1], n)
    return np.stack([np.interp(t, s, points[:, k]) for k in range(3)], axis=1)


def save_nifti(path, labels: np.ndarray, A: np.ndarray) -> None:
    img = nib.Nifti1Image(labels.astype(np.uint8), A)
    img.set_qform(A, code=1)
    img.set_sform(A, code=1)
    img.header.set_xyzt_units("mm")
    nib.save(img, str(path))


def save_seg_nrrd_lps(path, labels: np.ndarray, A_ras: np.ndarray, names: dict) -> None:
    flip = np.diag([-1.0, -1.0, 1.0])
    header = {"space": "left-posterior-superior",
              "space directions": (flip @ A_ras[:3, :3]).T,
              "space origin": flip @ A_ras[:3, 3], "kinds": ["domain"] * 3}
    for i, (value, name) in enumerate(names.items()):
        header[f"Segment{i}_ID"] = f"Segment_{i}"
        header[f"Segment{i}_Name"] = name
        header[f"Segment{i}_LabelValue"] = str(value)
        header[f"Segment{i}_Layer"] = "0"
    nrrd.write(str(path), labels.astype(np.uint8), header, compression_level=1)


@pytest.fixture(scope="module")
def phantom_labels():
    """The phantom voxelised (vessel = 3) with a distractor blob (label 7), and the grid."""
    vessel = load_vessel(bundled_mesh_path(), coords="ras")
    vc, fc, _ = vessel.capped()
    A, shape = oblique_grid(vc.min(axis=0), vc.max(axis=0), SPACING_MM, ANGLES_DEG)
    mask = voxelize(vc, fc, A, shape)
    labels = np.where(mask, VESSEL_LABEL, 0).astype(np.uint8)
    # a 2 mm ball well away from the vessels: a second label to choose against
    ijk = np.indices((12, 12, 12)).reshape(3, -1).T + 2
    labels[tuple(ijk.T)] = np.where(np.linalg.norm(ijk - 8, axis=1) < 5, 7, labels[tuple(ijk.T)])
    return labels, A, signed_volume(vc, fc)


def test_voxeliser_keeps_the_volume(phantom_labels):
    labels, A, volume = phantom_labels
    voxel = abs(np.linalg.det(A[:3, :3]))
    assert np.count_nonzero(labels == VESSEL_LABEL) * voxel == pytest.approx(volume, rel=0.01)


@pytest.fixture(scope="module")
def mesh_target():
    return target_from_vessel(None, "ica_pcom", progress=False)


def _copy_landmarks(dst) -> None:
    dst.write_text((bundled_mesh_path().with_suffix(".mrk.json")).read_text())


def test_nifti_label_map_plans_ica_pcom_like_the_mesh(tmp_path, phantom_labels, mesh_target):
    from plancore import Wire
    from robot import load_profile
    from tipplan_cli import pipeline

    labels, A, _ = phantom_labels
    seg = tmp_path / "cow_seg.nii.gz"
    save_nifti(seg, labels, A)
    _copy_landmarks(tmp_path / "cow_seg.mrk.json")  # found beside the image, as for meshes
    with pytest.raises(MeshFileError, match="2 labels.*--label N"):
        load_vessel(seg)
    profile = load_profile()
    result = pipeline.plan_from_vessel(
        seg, "ica_pcom", profile=profile, calibration=profile.calibration(),
        limits=profile.hardware_limits(), wire=Wire(), progress=False,
        anatomy_options={"label": VESSEL_LABEL})
    t = result.target
    assert t.vessel.coordinate_system == "RAS"
    assert t.vessel.ports == []  # closed where the segmentation stops
    err = np.linalg.norm(equal_arc(t.patient_points) - equal_arc(mesh_target.patient_points),
                         axis=1)
    assert err.mean() < 0.1
    assert err.max() < 0.2
    assert result.plan.errors.rms < 0.5
    assert not result.fit.penetrates


def test_nrrd_segmentation_in_lps_plans_the_same(tmp_path, phantom_labels, mesh_target):
    labels, A, _ = phantom_labels
    seg = tmp_path / "cow.seg.nrrd"
    save_seg_nrrd_lps(seg, labels, A, {VESSEL_LABEL: "vessels", 7: "blob"})
    with pytest.raises(MeshFileError, match=r"3 \(vessels\)"):
        load_vessel(seg)
    t = target_from_vessel(seg, "ica_pcom", label=VESSEL_LABEL, progress=False,
                           landmarks=bundled_mesh_path().with_suffix(".mrk.json"))
    assert t.vessel.coordinate_system == "LPS"  # the file's space, as loaded
    flip = np.array([-1.0, -1.0, 1.0])
    err = np.linalg.norm(equal_arc(t.patient_points * flip)
                         - equal_arc(mesh_target.patient_points), axis=1)
    assert err.mean() < 0.1


def _ball(A: np.ndarray, shape, centre_world: np.ndarray, radius_mm: float) -> np.ndarray:
    ijk = np.indices(shape).reshape(3, -1).T
    world = ijk @ A[:3, :3].T + A[:3, 3]
    return (np.linalg.norm(world - centre_world, axis=1) < radius_mm).reshape(shape)


def test_surface_lands_in_the_image_world(tmp_path):
    # a 3 mm ball on an oblique, anisotropic grid: the surface sits where the affine puts
    # the voxels (the world 3D Slicer shows), in NIfTI (RAS) and NRRD (LPS) alike
    A, shape = oblique_grid(np.array([-4.0, -4.0, -4.0]), np.array([4.0, 4.0, 4.0]),
                            (0.2, 0.25, 0.3), (30.0, 10.0, -25.0), margin_mm=0.5)
    A[:3, 3] += [40.0, -12.0, 7.0]
    centre = np.array([40.3, -11.8, 7.2])
    labels = _ball(A, shape, centre, 3.0).astype(np.uint8)
    save_nifti(tmp_path / "ball.nii", labels, A)
    save_seg_nrrd_lps(tmp_path / "ball.seg.nrrd", labels, A, {1: "ball"})
    ras = load_vessel(tmp_path / "ball.nii", keep="all")
    lps = load_vessel(tmp_path / "ball.seg.nrrd", keep="all")
    as_ras = load_vessel(tmp_path / "ball.seg.nrrd", coords="ras", keep="all")
    assert (ras.coordinate_system, lps.coordinate_system) == ("RAS", "LPS")
    for v, c in ((ras, centre), (lps, centre * [-1, -1, 1]), (as_ras, centre)):
        r = np.linalg.norm(v.vertices - c, axis=1)
        assert abs(r.mean() - 3.0) < 0.05  # the ball, not shrunk by the smoothing
        assert r.std() < 0.05
        assert signed_volume(v.vertices, v.faces) > 0  # outward normals
    np.testing.assert_allclose(as_ras.vertices, ras.vertices, atol=1e-9)
    with pytest.raises(UnitsError, match="drop --units m"):
        load_vessel(tmp_path / "ball.nii", units="m")
    with pytest.raises(MeshFileError, match="no voxel has label 5; labels present: 1"):
        load_vessel(tmp_path / "ball.nii", label=5)
    with pytest.raises(MeshFileError, match="--label applies to label maps"):
        load_vessel(bundled_mesh_path(), label=1)


def _cli_error(capsys, args: list[str]) -> str:
    """Run plan-tip; it must refuse with exit 2 and exactly one error line, no traceback."""
    from tipplan_cli.main import main

    assert main(args) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    (line,) = [ln.split("\r")[-1] for ln in err.splitlines() if "error:" in ln]
    return line


@pytest.mark.parametrize("command", [["--out", "OUT", "--no-report"], ["ports"]])
def test_one_voxel_mask_is_refused_in_one_line(tmp_path, capsys, command):
    labels = np.zeros((10, 10, 10), np.uint8)
    labels[5, 5, 5] = 1
    save_nifti(tmp_path / "one.nii", labels, np.diag([0.5, 0.5, 0.5, 1.0]))
    save_seg_nrrd_lps(tmp_path / "one.seg.nrrd", labels, np.diag([0.5, 0.5, 0.5, 1.0]),
                      {1: "speck"})
    args = [str(tmp_path / "OUT") if a == "OUT" else a for a in command]
    for name in ("one.nii", "one.seg.nrrd"):
        vessel = ["--vessel", str(tmp_path / name)]
        line = _cli_error(capsys, vessel + args if args[0] != "ports" else args + vessel)
        assert name in line and "1 voxel(s), too small or too thin" in line
    assert not (tmp_path / "OUT" / "plan.json").exists()


@pytest.mark.parametrize("command", [["--out", "OUT", "--no-report"], ["ports"]])
def test_rgb_nifti_is_refused_in_one_line(tmp_path, capsys, command):
    rgb = np.zeros((10, 10, 10), dtype=[("R", "u1"), ("G", "u1"), ("B", "u1")])
    rgb["R"][3:7, 3:7, 3:7] = 255
    nib.save(nib.Nifti1Image(rgb, np.diag([0.5, 0.5, 0.5, 1.0])), str(tmp_path / "rgb.nii"))
    args = [str(tmp_path / "OUT") if a == "OUT" else a for a in command]
    vessel = ["--vessel", str(tmp_path / "rgb.nii")]
    line = _cli_error(capsys, vessel + args if args[0] != "ports" else args + vessel)
    assert "rgb.nii: colour (RGB) voxels, not one label number per voxel" in line


def test_label_values_that_cannot_be_labels(tmp_path):
    A = np.diag([0.5, 0.5, 0.5, 1.0])
    for name, value, dtype, says in (("nan", np.nan, np.float32, "not whole numbers"),
                                     ("half", 1.5, np.float32, "not whole numbers"),
                                     ("huge", 1e300, np.float64, r"beyond \+/-2147483647"),
                                     ("complex", 1.0, np.complex64, "type complex64")):
        data = np.zeros((8, 8, 8), dtype)
        data[2:6, 2:6, 2:6] = value
        nib.save(nib.Nifti1Image(data, A), str(tmp_path / f"{name}.nii"))
        with pytest.raises(MeshFileError, match=says):
            load_vessel(tmp_path / f"{name}.nii")
    # whole numbers stored as floats are labels
    data = np.zeros((20, 20, 20), np.float32)
    data[4:16, 4:16, 4:16] = 2.0
    nib.save(nib.Nifti1Image(data, A), str(tmp_path / "float.nii"))
    cube = load_vessel(tmp_path / "float.nii", keep="all")
    assert np.ptp(cube.vertices, axis=0) == pytest.approx([6.0, 6.0, 6.0], abs=0.5)


def test_a_header_claiming_more_voxels_than_there_are_is_refused_before_reading(tmp_path):
    import io

    save_nifti(tmp_path / "one.nii", np.ones((10, 10, 10), np.uint8), np.eye(4))
    raw = (tmp_path / "one.nii").read_bytes()
    for shape, says in (((2000, 2000, 2000), r"8,000,000,000 voxels \(2000 x 2000 x 2000\), "
                                             r"more than a label map holds"),
                        ((100, 100, 100), "states 1,000,000 bytes of voxels, the file holds "
                                          "1,000")):
        h = nib.Nifti1Header.from_fileobj(io.BytesIO(raw))
        h.set_data_shape(shape)
        (tmp_path / "claims.nii").write_bytes(h.binaryblock + raw[348:])
        with pytest.raises(MeshFileError, match=says):
            load_vessel(tmp_path / "claims.nii")
    nrrd_text = ("NRRD0004\ntype: uint8\ndimension: 3\nspace: left-posterior-superior\n"
                 "sizes: 2000 2000 2000\nspace directions: (1,0,0) (0,1,0) (0,0,1)\n"
                 "encoding: raw\n\n")
    (tmp_path / "claims.nrrd").write_bytes(nrrd_text.encode() + bytes(1000))
    with pytest.raises(MeshFileError, match="8,000,000,000 voxels"):
        load_vessel(tmp_path / "claims.nrrd")
