"""albedo.dask on a real Dask cluster on this machine (a LocalCluster of two
worker processes): four overlapping tiles of an airborne survey calibrated
together give the k_d of the single-process multi-input run."""

import subprocess

import numpy as np
from dask.distributed import Client, LocalCluster

import albedo
import albedo.dask
from test_albedo import cli, shared


def tiles_of(survey, folder, overlap=10.0):
    """A 2×2 tiling of the survey, each tile grown by `overlap` metres into
    its neighbours (as a LAScatalog buffer), written as LAS."""
    cloud = albedo.read(survey)
    x, y = cloud.x, cloud.y
    mx, my = np.median(x), np.median(y)
    paths = []
    for k, (sx, sy) in enumerate([(-1, -1), (1, -1), (-1, 1), (1, 1)]):
        inside = (sx * (x - mx) >= -overlap) & (sy * (y - my) >= -overlap)
        path = folder / f"tile{k}.las"
        albedo.write(cloud.select(np.flatnonzero(inside)), path)
        paths.append(path)
    origin = (float(mx), float(my), float(np.median(cloud.z)) + 3000.0)
    return paths, origin


def test_four_tiles_on_two_workers_equal_the_single_process_run(tmp_path):
    tiles, origin = tiles_of(shared("las_als/sample_c.las"), tmp_path)
    one, many = tmp_path / "one", tmp_path / "many"
    one.mkdir()
    many.mkdir()
    subprocess.run(
        [cli(), "reflectance", *map(str, tiles), "--self-calibrate", "--out-dir", str(one),
         "--origin", ",".join(map(str, origin))],
        check=True,
        capture_output=True,
    )
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        assert len(client.scheduler_info()["workers"]) == 2
        r = albedo.dask.reflectance(tiles, many, client, origin=origin)
    assert r["joint"]["tie_patches"] > 0, r["joint"]
    assert len(r["joint"]["input_gain"]) == 4
    assert len(r["inputs"]) == 4 and all(s["with_kd"] > 1000 for s in r["inputs"])
    assert (many / "calibration.toml").read_text() == (one / "calibration.toml").read_text()
    for t in tiles:
        a = albedo.read(one / t.name)["kd"]
        b = albedo.read(many / t.name)["kd"]
        assert a.shape == b.shape
        assert np.array_equal(np.isnan(a), np.isnan(b))
        assert np.nanmax(np.abs(a - b)) <= 1e-6, t.name


def test_bad_requests_raise_before_any_work(tmp_path):
    import pytest

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        with pytest.raises(albedo.BadInputError, match="out_dir must exist"):
            albedo.dask.reflectance(["a.las"], tmp_path / "nope", client)
        with pytest.raises(albedo.UsageError, match="2 origins for 1 inputs"):
            albedo.dask.reflectance(["a.las"], tmp_path, client, origins=[(0, 0, 0)] * 2)
        with pytest.raises(albedo.AlbedoError, match="missing.las"):
            albedo.dask.reflectance([tmp_path / "missing.las"], tmp_path, client, origin=(0, 0, 0))


def test_two_stations_with_the_scenes_curves_equal_the_single_process_run(tmp_path):
    # The two-positions preset: a glossy column and foliage get curves of
    # their own, found over both stations pooled (the CLI's log says so);
    # the cluster's steps must find the same ones.
    albedo.simulate(tmp_path / "tp", preset="two-positions")
    stations = [tmp_path / "tp" / f"station{k}.ply" for k in (1, 2)]
    one, many = tmp_path / "one", tmp_path / "many"
    one.mkdir()
    many.mkdir()
    run = subprocess.run(
        [cli(), "reflectance", *map(str, stations), "--self-calibrate", "--out-dir", str(one)],
        check=True,
        capture_output=True,
        text=True,
    )
    assert "inputs pooled" in run.stderr and " 0 shiny" not in run.stderr, run.stderr
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        r = albedo.dask.reflectance(stations, many, client)
    assert all(s["model"] == "auto" and s["materials"] for s in r["inputs"]), r["inputs"]
    for s in stations:
        a = albedo.read(one / s.name)["kd"]
        b = albedo.read(many / s.name)["kd"]
        assert np.array_equal(np.isnan(a), np.isnan(b))
        assert np.nanmax(np.abs(a - b)) <= 1e-6, s.name


def test_curves_that_do_not_fit_the_input_are_refused_and_nothing_is_written(tmp_path):
    import pytest

    from albedo import _albedo

    scan = tmp_path / "sculpture.ply"
    albedo.simulate(scan, preset="sculpture")
    truth = str(tmp_path / "sculpture.true_calibration.toml")
    out = tmp_path / "out"
    out.mkdir()
    n = len(albedo.read(scan).x)
    curve = {"name": "glossy", "model": "blinn-phong", "params": [0.0, 0.0, 40.0],
             "kd": 0.3, "ks": 0.2}
    short = np.zeros(n - 1, dtype=np.uint16)
    with pytest.raises(albedo.BadInputError, match=f"assigned to {n - 1} points, the input has {n}"):
        _albedo.survey_apply(scan, out, calibration=truth, model="auto", curves=[curve], assigned=short)
    with pytest.raises(albedo.UsageError, match="unknown model 'phong'"):
        _albedo.survey_apply(scan, out, calibration=truth, model="auto", curves=[dict(curve, model="phong")],
                             assigned=short)
    with pytest.raises(albedo.UsageError, match="with 2 parameters"):
        _albedo.survey_apply(scan, out, calibration=truth, model="auto", curves=[dict(curve, params=[0.0, 40.0])],
                             assigned=short)
    with pytest.raises(albedo.UsageError, match="curves= without assigned="):
        _albedo.survey_apply(scan, out, calibration=truth, model="auto", curves=[curve])
    assert list(out.iterdir()) == []
    # Given and fitting, the curve is used: every point under it.
    every = np.zeros(n, dtype=np.uint16)
    (s,) = _albedo.survey_apply(scan, out, calibration=truth, model="auto", curves=[curve], assigned=every)
    assert s["materials"] == ["glossy"] and s["with_kd"] > 1000, s
