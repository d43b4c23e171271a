"""albedo from Python: the same library as the CLI, on real files.

The shared scans live in ../shared/data beside the repository
(ALBEDO_SHARED_DATA elsewhere); tests that need them are skipped loudly
when the folder is absent. The CLI comparison runs the `albedo` binary the
Rust tests build (ALBEDO_BIN, else target/release or target/debug).
"""

import json
import os
import shutil
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

import albedo

REPO = Path(__file__).resolve().parents[2]
DATA = Path(os.environ.get("ALBEDO_SHARED_DATA", REPO.parent / "shared" / "data"))


def shared(rel):
    if not (DATA / "README.md").is_file():
        pytest.skip(f"!!!!!!!!!! SKIPPED: shared LiDAR data not found at {DATA} !!!!!!!!!!")
    return DATA / rel


def cli():
    given = os.environ.get("ALBEDO_BIN")
    if given:
        return given
    for profile in ("release", "debug"):
        p = REPO / "target" / profile / "albedo"
        if p.is_file():
            return str(p)
    found = shutil.which("albedo")
    if found:
        return found
    pytest.fail("no albedo binary: build it (cargo build -p albedo-cli) or set ALBEDO_BIN")


def test_import_is_quick():
    code = "import time; t = time.perf_counter(); import albedo; print(time.perf_counter() - t)"
    seconds = float(subprocess.check_output([sys.executable, "-c", code], text=True))
    assert seconds <= 0.2, f"import albedo took {seconds:.3f} s"


def test_read_gives_arrays_and_what_the_file_says():
    cloud = albedo.read(shared("e57_pumpA/pumpAVisualReferenceImage.e57"))
    assert len(cloud) == 155201
    assert cloud.x.dtype == np.float64 and cloud.x.shape == (len(cloud),)
    assert cloud.intensity.dtype == np.float32
    assert 0.0 <= float(np.nanmin(cloud.intensity)) and float(np.nanmax(cloud.intensity)) <= 1.0
    assert cloud.origin is not None
    assert cloud.intensity_source == "intensity"
    assert "x" in cloud and "intensity" in cloud and "kd" not in cloud
    with pytest.raises(KeyError, match="no field 'kd'"):
        cloud["kd"]
    assert "Cloud 155201 points" in repr(cloud)


def test_kd_equals_the_clis_exactly(tmp_path):
    frame = shared("semantickitti_seq00/velodyne/000000.bin")
    out = albedo.reflectance(albedo.read(frame), self_calibrate=True)
    kd = out["kd"]
    for name in ("kd", "kd_stderr", "ks", "range", "incidence_deg", "nx"):
        assert out[name].shape == kd.shape, name
    subprocess.run(
        [cli(), "reflectance", str(frame), str(tmp_path / "kd.ply"), "--self-calibrate"],
        check=True,
        capture_output=True,
    )
    from_cli = albedo.read(tmp_path / "kd.ply")["kd"]
    assert np.array_equal(kd, from_cli, equal_nan=True)
    assert np.isfinite(kd).sum() > 90_000


def test_normals_segment_roc_and_write(tmp_path):
    scan = tmp_path / "scan.ply"
    report = albedo.simulate(scan, preset="sculpture")
    assert report["points"] > 90_000
    cloud = albedo.read(scan)
    g = albedo.normals(cloud, k=16)
    assert set(g) >= {"nx", "ny", "nz", "range", "incidence_deg"}
    assert np.nanmax(g["incidence_deg"]) <= 90.0
    cal = tmp_path / "cal.toml"
    cal.write_text('[attenuation]\nmodel = "inverse-square"\na = 40.0\nnear = 20.0\n')
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        out = albedo.reflectance(cloud, calibration=cal, k_normals=20)
    assert any("grazing" in str(w.message) for w in said), [str(w.message) for w in said]
    segments = albedo.segment(cloud, out["kd"])
    assert segments.dtype == np.int32 and segments.max() >= 1
    # The simulated scan is organized: its grid graph segments it too (here,
    # without standard errors, the bronze's largest segment covers it 0.31
    # against 0.37 with the k nearest).
    on_grid = albedo.segment(cloud, out["kd"], neighbours="grid")
    bronze = cloud["label"] == 3

    def best_iou(seg):
        ids, counts = np.unique(seg[bronze & (seg >= 0)], return_counts=True)
        top = ids[np.argmax(counts)]
        return (bronze & (seg == top)).sum() / (bronze | (seg == top)).sum()

    assert on_grid.max() >= 1 and not np.array_equal(on_grid, segments)
    assert best_iou(on_grid) > 0.25 and best_iou(segments) > 0.25, (best_iou(on_grid), best_iou(segments))
    # Merged by reflectance behaviour (the CLI's --merge-by-model): fewer
    # segments, and the bronze's largest holds more of it.
    merged = albedo.segment(
        cloud, out["kd"], merge_by_model=True, incidence_deg=out["incidence_deg"], ks=out["ks"]
    )
    assert 0 < merged.max() < segments.max(), (merged.max(), segments.max())
    assert best_iou(merged) > best_iou(segments) + 0.1, (best_iou(merged), best_iou(segments))
    # The default merges where the incidence is there (as the CLI's region
    # method); False keeps the grown regions (--no-merge).
    mapped = dict(incidence_deg=out["incidence_deg"], ks=out["ks"])
    assert np.array_equal(albedo.segment(cloud, out["kd"], **mapped), merged)
    # Given the incidence, points past the grazing limit (their kd is their
    # mapped neighbours' fit) grow no region but join their neighbours'.
    own = np.where(out["incidence_deg"] > 80.0, np.nan, out["kd"])
    assert np.array_equal(albedo.segment(cloud, out["kd"], merge_by_model=False, **mapped), albedo.segment(cloud, own))
    assert not np.array_equal(albedo.segment(cloud, own), segments)
    with pytest.raises(albedo.BadInputError, match="incidence_deg"):
        albedo.segment(cloud, out["kd"], merge_by_model=True)
    with pytest.raises(albedo.UsageError, match="incidence_deg has 3 values"):
        albedo.segment(cloud, out["kd"], merge_by_model=True, incidence_deg=np.array([1.0, 2.0, 3.0]))
    flat = albedo.from_arrays(cloud["x"], cloud["y"], cloud["z"], intensity=cloud.intensity)
    with pytest.raises(albedo.UsageError, match="organized"):
        albedo.segment(flat, out["kd"], neighbours="grid")
    with pytest.raises(albedo.UsageError, match="'knn' or 'grid'"):
        albedo.segment(cloud, out["kd"], neighbours="octree")
    r = albedo.roc(out["kd"], cloud["label"], positive=[3])
    assert 0.5 < r["auc"] <= 1.0
    assert set(r["youden"]) >= {"accuracy", "sensitivity", "specificity", "iou"}
    lost = albedo.write(cloud, tmp_path / "copy.laz")
    assert isinstance(lost, list)
    assert len(albedo.read(tmp_path / "copy.laz")) == len(cloud)


def test_default_normals_are_the_cli_s_jet_and_closer_to_the_truth_on_the_bronze(tmp_path):
    scan = tmp_path / "scan.ply"
    albedo.simulate(scan, preset="sculpture")
    cloud = albedo.read(scan)
    default, jet, plain = albedo.normals(cloud), albedo.normals(cloud, jet=True), albedo.normals(cloud, jet=False)
    for flags, mine in ([], default), (["--jet"], jet), (["--no-jet"], plain):
        out = tmp_path / "n.ply"
        subprocess.run([cli(), "normals", str(scan), str(out), *flags], check=True, capture_output=True)
        assert np.allclose(albedo.read(out)["nx"], mine["nx"], atol=1e-6, equal_nan=True), flags
    # With the adaptive size (the default) the jet is on: --jet adds nothing here.
    assert np.allclose(default["nx"], jet["nx"], atol=1e-6, equal_nan=True)

    def error_deg(g):
        dot = np.abs(g["nx"] * cloud["nx_true"] + g["ny"] * cloud["ny_true"] + g["nz"] * cloud["nz_true"])
        e = np.degrees(np.arccos(np.clip(dot, 0.0, 1.0)))
        return np.nanmedian(e[cloud["label"] == 3])

    # The adaptive rule's bend term took the plane's normals' median on the
    # bronze from 2.20° to 1.10°; the jet's, at the point, is 0.75°.
    assert error_deg(jet) < 0.8 * error_deg(plain) and error_deg(plain) < 1.5, (error_deg(jet), error_deg(plain))


def test_model_auto_is_the_cli_s_and_flattens_the_statue_s_highlight(tmp_path):
    scene = Path(__file__).resolve().parents[2] / "examples" / "scenes" / "statue.toml"
    scan = tmp_path / "statue.ply"
    albedo.simulate(scan, scene=scene)
    cal = tmp_path / "statue.true_calibration.toml"
    out = tmp_path / "kd.ply"
    subprocess.run([cli(), "reflectance", str(scan), str(out), "--calibration", str(cal), "--model", "auto"],
                   check=True, capture_output=True)
    cloud = albedo.read(scan)
    mine = albedo.reflectance(cloud, calibration=cal, model="auto")
    _agree(albedo.read(out)["kd"], mine["kd"])
    bronze = (cloud["label"] == 3) & np.isfinite(mine["kd"]) & (mine["kd_material"] >= 0)
    assert bronze.sum() > 0.9 * (cloud["label"] == 3).sum()
    ratio = mine["kd"][bronze] / cloud["kd_true"][bronze]
    assert np.percentile(ratio, 95) < 1.1, np.percentile(ratio, [5, 50, 95])


def test_two_stations_calibrated_together_agree_in_the_cli_and_in_process(tmp_path):
    albedo.simulate(tmp_path / "tp", preset="two-positions")
    (tmp_path / "joint").mkdir()
    subprocess.run(
        [
            cli(),
            "reflectance",
            str(tmp_path / "tp/station1.ply"),
            str(tmp_path / "tp/station2.ply"),
            "--self-calibrate",
            "--out-dir",
            str(tmp_path / "joint"),
        ],
        check=True,
        capture_output=True,
    )
    r = albedo.compare(tmp_path / "joint/station1.ply", tmp_path / "joint/station2.ply", control=20)
    pair = r["pairs"][0]
    assert pair["field"]["median_abs_log_diff"] <= 0.05, json.dumps(pair["field"])
    assert pair["intensity"]["median_abs_log_diff"] > 0.5
    # The same run in this process: albedo.survey is the CLI's multi-input job.
    (tmp_path / "here").mkdir()
    stations = [tmp_path / "tp/station1.ply", tmp_path / "tp/station2.ply"]
    report = albedo.survey(stations, tmp_path / "here", self_calibrate=True)
    assert report["joint"] is True and len(report["inputs"]) == 2, report
    assert all(s["model"] == "auto" for s in report["inputs"]), report
    assert report["calibrations"] == [str(tmp_path / "here/calibration.toml")], report
    for n in ("station1.ply", "station2.ply"):
        a, b = albedo.read(tmp_path / "joint" / n), albedo.read(tmp_path / "here" / n)
        assert np.array_equal(a["kd"], b["kd"], equal_nan=True), n
    with pytest.raises(albedo.UsageError, match="not both"):
        albedo.survey(stations, tmp_path / "here", self_calibrate=True, calibration="c.toml")


def test_model_auto_under_a_self_calibration_is_the_cli_s(tmp_path):
    # The scene's own curves replace the self-calibration's g(θ) where a
    # surface falls unlike the scene (the glossy column, the foliage).
    albedo.simulate(tmp_path / "tp", preset="two-positions")
    scan = tmp_path / "tp/station1.ply"
    out = tmp_path / "auto.ply"
    subprocess.run([cli(), "reflectance", str(scan), str(out), "--self-calibrate", "--model", "auto"],
                   check=True, capture_output=True)
    cloud = albedo.read(scan)
    mine = albedo.reflectance(cloud, self_calibrate=True, model="auto")
    _agree(albedo.read(out)["kd"], mine["kd"])
    assert (mine["kd_material"] >= 0).sum() > 1000


def test_bad_input_raises_an_albedo_error_naming_the_file(tmp_path):
    bad = tmp_path / "broken.las"
    bad.write_bytes(b"LASF" + b"\0" * 50)
    with pytest.raises(albedo.BadInputError, match="broken.las"):
        albedo.read(bad)
    with pytest.raises(albedo.AlbedoError, match="missing.ply"):
        albedo.read(tmp_path / "missing.ply")
    xyz = tmp_path / "plain.csv"
    xyz.write_text("x,y,z\n0,0,0\n1,0,0\n0,1,0\n")
    with pytest.raises(albedo.BadInputError, match="no intensity"):
        albedo.reflectance(albedo.read(xyz, origin=(0, 0, 5)))
    with pytest.raises(albedo.UsageError, match="model"):
        albedo.reflectance(albedo.read(xyz, origin=(0, 0, 5)), model="nope")
    with pytest.raises(albedo.UsageError):
        albedo.simulate(tmp_path / "x.ply")
    with pytest.raises(albedo.BadInputError, match="does not exist"):
        albedo.write(albedo.read(xyz), tmp_path / "no" / "such.ply")


def test_the_gil_is_released_while_albedo_works():
    import threading

    frame = shared("semantickitti_seq00/velodyne/000001.bin")
    cloud = albedo.read(frame)
    ticks = []
    done = threading.Event()

    def tick():
        while not done.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.005)

    t = threading.Thread(target=tick)
    t.start()
    start = time.perf_counter()
    albedo.reflectance(cloud, self_calibrate=True)
    seconds = time.perf_counter() - start
    done.set()
    t.join()
    during = [x for x in ticks if start <= x <= start + seconds]
    # A held GIL would stop the ticker for the whole call.
    assert len(during) >= 0.3 * seconds / 0.005, (len(during), seconds)


def test_arrays_in_from_other_libraries():
    # As laspy gives them: float64 coordinates, uint16 intensity, uint8 classes.
    g = np.mgrid[0:60, 0:60].reshape(2, -1) * 0.05
    x, y = g[0].astype(np.float64), g[1].astype(np.float64)
    z = np.zeros_like(x)
    r2 = x**2 + y**2 + 4.0
    intensity = (30000.0 * 2.0 / np.sqrt(r2) / r2 * 4.0).astype(np.uint16)
    cls = np.where(x > 1.5, 6, 2).astype(np.uint8)
    c = albedo.from_arrays(x, y, z + 0.0, intensity=intensity, fields={"classification": cls},
                           origin=(0.0, 0.0, 2.0), name="laspy")
    assert len(c) == 3600 and c.intensity_source == "intensity"
    assert np.array_equal(c["classification"], cls.astype(np.float64))
    out = albedo.reflectance(c, k_normals=16)
    assert np.isfinite(out["kd"]).sum() > 3000
    with pytest.raises(albedo.UsageError, match="values for 3600 points"):
        albedo.from_arrays(x, y, z, fields={"bad": np.zeros(3)})


def test_a_trajectory_from_the_cli_gives_the_same_ranges_in_python(tmp_path):
    laz = shared("las_als/autzen_trim.laz")
    csv, out = tmp_path / "t.csv", tmp_path / "a.ply"
    subprocess.run([cli(), "normals", str(laz), str(out), "--k", "16",
                    "--write-trajectory", str(csv)], check=True, capture_output=True)
    cloud = albedo.read(laz, trajectory=csv)
    g = albedo.normals(cloud, k=16)
    cli_range = albedo.read(out)["range"]
    assert np.allclose(g["range"], cli_range, rtol=1e-6, equal_nan=True)
    with pytest.raises(albedo.BadInputError, match="time,x,y,z"):
        (tmp_path / "bad.csv").write_text("x,y,z\n0,0,1\n")
        albedo.read(laz, trajectory=tmp_path / "bad.csv")



def _spearman(a, b):
    m = np.isfinite(a) & np.isfinite(b)
    rank = lambda v: np.argsort(np.argsort(v, kind="stable"), kind="stable")
    return float(np.corrcoef(rank(a[m]), rank(b[m]))[0, 1])


@pytest.mark.parametrize("frame", ["OS-2-128-U1_v2.3.0_1024x10_frame0.pcd",
                                   "OS-1-32-G_v2.1.1_1024x10_frame0.pcd"])
def test_ouster_range_and_beam_calibration_from_the_cli(tmp_path, frame):
    """The CLI's self-calibration of an Ouster frame against the sensor's own
    range-calibrated reflectivity: signal / (Z(r) · beam gain), read from the
    calibration.toml `albedo reflectance --self-calibrate` writes, ranks the
    points as reflectivity does better than raw signal. (k_d is also
    corrected for the incidence angle, which reflectivity is not.)"""
    import tomllib
    pcd = shared(f"ouster/{frame}")
    out = tmp_path / "kd.ply"
    subprocess.run([cli(), "reflectance", str(pcd), str(out), "--self-calibrate"],
                   check=True, capture_output=True)
    cal = tomllib.loads((tmp_path / "kd_calibration.toml").read_text())
    c = albedo.read(out)
    assert "signal" in c
    signal, refl, r = c["signal"], c["reflectivity"], c["range"]
    z = np.interp(r, cal["attenuation"]["range"], cal["attenuation"]["factor"])
    gain = np.asarray(cal["beams"]["gain"])[c["ring"].astype(int)]
    ok = (signal > 0) & (refl > 0) & np.isfinite(r)
    raw = _spearman(signal[ok], refl[ok])
    corrected = _spearman((signal / (z * gain))[ok], refl[ok])
    kd = _spearman(c["kd"][ok], refl[ok])
    print(f"{frame}: Spearman with reflectivity over {ok.sum()} points: raw signal {raw:.4f}, "
          f"signal/(Z·gain) {corrected:.4f}, k_d {kd:.4f}")
    assert corrected > raw + 0.01


def _kd_of_cli_and_python(out, path, cli_flags, **kwargs):
    """k_d from `albedo reflectance PATH OUT --self-calibrate CLI_FLAGS` and
    from `albedo.reflectance(..., self_calibrate=True, **kwargs)`."""
    subprocess.run([cli(), "reflectance", str(path), str(out), "--self-calibrate", *cli_flags],
                   check=True, capture_output=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mine = albedo.reflectance(albedo.read(path), self_calibrate=True, **kwargs)["kd"]
    return albedo.read(out)["kd"], mine


def _agree(theirs, mine):
    assert mine.shape == theirs.shape
    close = np.isclose(mine, theirs, rtol=1e-5, equal_nan=True)
    assert close.mean() > 0.999, close.mean()


def test_range_smoothness_is_the_cli_s(tmp_path):
    frame = shared("semantickitti_seq00/velodyne/000000.bin")
    theirs, mine = _kd_of_cli_and_python(tmp_path / "kd.ply", frame, ["--range-smoothness", "1e-4"],
                                         range_smoothness=1e-4)
    _agree(theirs, mine)
    cloud = albedo.read(frame)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rough = albedo.reflectance(cloud, self_calibrate=True, range_smoothness=1e-7)["kd"]
    assert np.nanmedian(np.abs(np.log(rough / mine))) > 0.01
    with pytest.raises(albedo.UsageError, match="positive"):
        albedo.reflectance(cloud, self_calibrate=True, range_smoothness=0.0)


def test_strips_by_point_source_id_match_the_cli(tmp_path):
    las = shared("las_als/sample_c.las")
    theirs, mine = _kd_of_cli_and_python(tmp_path / "strips.las", las, ["--by", "point_source_id"],
                                         by="point_source_id")
    _agree(theirs, mine)
    with pytest.raises(albedo.BadInputError, match="no field flight"):
        albedo.reflectance(albedo.read(las), self_calibrate=True, by="flight")

