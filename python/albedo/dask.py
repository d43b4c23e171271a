"""albedo on a cluster: the reflectance of many tiles (or strips, or
stations) of one survey through a ``dask.distributed`` client.

Three steps, each the same library code as ``albedo reflectance TILES...
--self-calibrate --out-dir DIR`` runs in one process:

1. *map*: each tile is read, its geometry computed and its surface patches
   found on a worker; the worker returns the tile's patched points (x y z,
   normal, range, angle, log intensity, patch: about 50 bytes a point);
2. *reduce*: one task ties the patches that different tiles see of the
   same surface and solves one Z(r), one g(θ), the ring gains and a gain
   per tile, written to ``out_dir/calibration.toml`` with its plots;
3. *map*: each tile's k_d map under that calibration, written to
   ``out_dir/<tile stem>.<ext>``.

With ``model="auto"`` (the default for several tiles self-calibrated
together) two steps come between the last two, as in one process: each
tile's first map under the default model and its samples for the curve
search (*map*: position, k_d and its error, range, angle and ratio, about
50 bytes a point), then the search for the scene's curves over all tiles
pooled (*reduce*: a surface two tiles or stations see is one segment,
fitted over the angles of both); step 3 maps each tile under its share.

The k_d equals the single-process run's. The reduces hold every tile's
patched points (the curve search: every point) at once, so they need the
memory of those; the maps scale with the workers. Every worker must see
the input files and ``out_dir`` at the same paths (a shared file system).

>>> from dask.distributed import Client, LocalCluster
>>> import albedo.dask
>>> with Client(LocalCluster(n_workers=2, threads_per_worker=1)) as client:
...     albedo.dask.reflectance(tiles, "kd/", client, origin=(x0, y0, 3000.0))
"""

import os

from . import _albedo


def _samples(path, origin, k_normals):
    return _albedo.survey_samples(path, origin=origin, k_normals=k_normals)


def _solve(samples, calibration, per_ring, no_per_ring):
    return _albedo.survey_solve(
        samples, calibration, per_ring=per_ring, no_per_ring=no_per_ring
    )


def _apply(path, out_dir, calibration, origin, options, curves=None, assigned=None):
    return _albedo.survey_apply(
        path, out_dir, calibration=calibration, origin=origin, curves=curves,
        assigned=assigned, **options
    )[0]


_CURVE_OPTIONS = ("k", "k_normals", "shape", "grazing_limit")


def _curve_samples(path, calibration, origin, options):
    kept = {k: v for k, v in options.items() if k in _CURVE_OPTIONS}
    return _albedo.survey_curve_samples(path, calibration=calibration, origin=origin, **kept)


def _pooled_curves(samples):
    return _albedo.survey_pooled_curves(samples)


def reflectance(
    paths,
    out_dir,
    client,
    *,
    self_calibrate=True,
    calibration=None,
    origin=None,
    origins=None,
    k_normals=None,
    per_ring=False,
    no_per_ring=False,
    **options,
):
    """The k_d map of every input on the cluster behind ``client``.

    ``paths``: the inputs (one survey, one frame); ``out_dir``: an existing
    folder; ``origin`` one sensor position for all inputs, or ``origins``
    one per input; ``calibration`` a calibration.toml to apply instead of
    self-calibrating. Other keywords (``k``, ``model``, ``shape``,
    ``grazing_limit``, ``to``) are those of ``albedo reflectance``; as
    there, several inputs self-calibrated together map with
    ``model="auto"`` unless ``model`` is given.

    Returns ``{"inputs": [summary per input], "calibration": path,
    "joint": {tie_patches, input_gain, ...} or None}``.
    """
    paths = [os.fspath(p) for p in paths]
    out_dir = os.fspath(out_dir)
    if not os.path.isdir(out_dir):
        raise _albedo.BadInputError(f"{out_dir}: is not a folder (out_dir must exist)")
    if origins is None:
        origins = [origin] * len(paths)
    if len(origins) != len(paths):
        raise _albedo.UsageError(f"{len(origins)} origins for {len(paths)} inputs")
    joint = None
    if self_calibrate:
        if calibration is not None:
            raise _albedo.UsageError("give calibration= or self_calibrate=True, not both")
        samples = client.map(_samples, paths, origins, [k_normals] * len(paths), pure=False)
        calibration = os.path.join(out_dir, "calibration.toml")
        joint = client.submit(_solve, samples, calibration, per_ring, no_per_ring, pure=False).result()
    options = dict(options, k_normals=k_normals)
    if joint is not None and len(paths) > 1:
        # As `albedo reflectance IN1 IN2 ... --self-calibrate --out-dir`:
        # several inputs calibrated together map with the scene's own
        # curves unless a model is named.
        options.setdefault("model", "auto")
    n = len(paths)
    curves, assigned = None, [None] * n
    if options.get("model") == "auto" and n > 1:
        # The scene's curves over every input pooled, as the CLI finds them.
        shares = client.map(
            _curve_samples, paths, [calibration] * n, origins, [options] * n, pure=False
        )
        pooled = client.submit(_pooled_curves, shares, pure=False).result()
        curves = pooled["curves"]
        assigned = pooled["assigned"] if curves else [None] * n
    done = client.map(
        _apply, paths, [out_dir] * n, [calibration] * n, origins, [options] * n,
        [curves] * n, assigned, pure=False
    )
    return {"inputs": client.gather(done), "calibration": calibration, "joint": joint}
