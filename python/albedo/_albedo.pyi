"""Type stubs of albedo's native module (pyo3)."""

from os import PathLike
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

_Path = Union[str, "PathLike[str]"]

class AlbedoError(Exception):
    """Base of every error albedo raises."""

class BadInputError(AlbedoError):
    """A file cannot be read or written as asked: the message names it and the problem."""

class UsageError(AlbedoError):
    """The request cannot be met (an unknown format, a missing field, a bad option)."""

class Cloud:
    """A point cloud read by albedo: coordinates, intensity and every field.

    >>> c = albedo.read("scan.e57")
    >>> len(c), c.intensity_source, c.origin
    >>> c["kd"] if "kd" in c else None
    """

    def __len__(self) -> int: ...
    @property
    def x(self) -> npt.NDArray[np.float64]: ...
    @property
    def y(self) -> npt.NDArray[np.float64]: ...
    @property
    def z(self) -> npt.NDArray[np.float64]: ...
    @property
    def intensity(self) -> Optional[npt.NDArray[np.float32]]:
        """The intensity normalised to [0, 1], or None."""
    @property
    def intensity_source(self) -> Optional[str]: ...
    @property
    def origin(self) -> Optional[Tuple[float, float, float]]: ...
    @property
    def grid(self) -> Optional[Tuple[int, int]]: ...
    @property
    def path(self) -> str: ...
    def field_names(self) -> List[str]: ...
    def select(self, indices: npt.ArrayLike) -> "Cloud":
        """The points at ``indices`` (int64), in that order, with every field."""
    def fields(self) -> Dict[str, npt.NDArray[np.float64]]: ...
    def __contains__(self, name: str) -> bool: ...
    def __getitem__(self, name: str) -> npt.NDArray[np.float64]:
        """Any field by name; "intensity" normalised to [0, 1], the intensity's own channel
        ("signal", "remission", ...) in the file's units."""

def read(
    path: _Path,
    *,
    format: Optional[str] = None,
    intensity_field: Optional[str] = None,
    origin: Optional[Tuple[float, float, float]] = None,
    strict: bool = False,
    trajectory: Optional[_Path] = None,
) -> Cloud:
    """Reads LAS/LAZ, E57, PLY, PCD, KITTI .bin, nuScenes .pcd.bin or CSV.

    ``trajectory``: a CSV ``time,x,y,z[,line]`` (the CLI's ``--trajectory``)
    giving the sensor's position at each point's gps_time.

    >>> cloud = albedo.read("frame.pcd", origin=(0, 0, 0))
    """

def from_arrays(
    x: npt.ArrayLike,
    y: npt.ArrayLike,
    z: npt.ArrayLike,
    *,
    intensity: Optional[npt.ArrayLike] = None,
    fields: Optional[Dict[str, npt.ArrayLike]] = None,
    origin: Optional[Tuple[float, float, float]] = None,
    name: str = "arrays",
) -> Cloud:
    """A cloud from arrays (laspy's ``las.x``, ``las.intensity``; Open3D's
    ``np.asarray(pcd.points)[:, 0]`` ...). Intensity is raw, in its own units.

    >>> las = laspy.read("survey.las")
    >>> c = albedo.from_arrays(las.x, las.y, las.z, intensity=np.asarray(las.intensity),
    ...                        fields={"classification": np.asarray(las.classification)})
    """

def write(cloud: Cloud, path: _Path, *, to: Optional[str] = None) -> List[str]:
    """Writes the cloud atomically; returns the fields the format could not keep."""

def normals(cloud: Cloud, *, k: Optional[int] = None) -> Dict[str, npt.NDArray[np.float64]]:
    """nx ny nz curvature planarity range incidence_deg (adaptive k unless given).

    >>> g = albedo.normals(cloud, k=16)
    >>> g["incidence_deg"].max() <= 90
    """

def reflectance(
    cloud: Cloud,
    *,
    calibration: Optional[_Path] = None,
    self_calibrate: bool = False,
    materials: Optional[_Path] = None,
    k: int = 20,
    k_normals: Optional[int] = None,
    model: str = "blinn-phong",
    shape: Optional[float] = None,
    grazing_limit: float = 80.0,
    bilateral: bool = True,
    per_ring: bool = False,
    no_per_ring: bool = False,
    by: Optional[str] = None,
) -> Dict[str, npt.NDArray[np.float64]]:
    """The k_d map, exactly as ``albedo reflectance`` computes it.

    ``by="point_source_id"`` (the CLI's ``--by``): each group is a scan of its
    own — with ``self_calibrate`` one joint calibration with a gain each, with
    ``calibration`` each group's ``[scans]`` gain — mapped from its own points.

    Returns kd, kd_stderr, ks and the geometry fields it computed
    (nx ny nz curvature planarity range incidence_deg) by name.

    >>> out = albedo.reflectance(albedo.read("000000.bin"), self_calibrate=True)
    >>> out["kd"]
    """

def segment(
    cloud: Cloud,
    kd: npt.ArrayLike,
    *,
    tolerance: Optional[float] = None,
    k: int = 10,
    min_size: int = 50,
    neighbours: str = "knn",
    merge_by_model: Optional[bool] = None,
    incidence_deg: Optional[npt.ArrayLike] = None,
    ks: Optional[npt.ArrayLike] = None,
    grazing_limit: float = 80.0,
) -> npt.NDArray[np.int32]:
    """Region growing by k_d: a segment id per point, largest first (-1: none).

    neighbours="grid" grows over an organized cloud's row × column grid (the
    CLI's ``--neighbours grid``); UsageError where the cloud has none.
    Touching regions that one fitted reflectance model explains as well are
    then merged, as the CLI's ``segment --method region`` does, where the
    cloud has ``incidence_deg`` — its own field, or the array given here with
    ``ks`` as ``albedo.reflectance`` returns them. merge_by_model=True
    requires it (else BadInputError); False keeps the grown regions (the
    CLI's ``--no-merge``). Points seen above ``grazing_limit`` degrees (their
    kd is their neighbours' fit, ``albedo.reflectance``) grow no region and
    join their neighbours' segment, as in the CLI."""

def compare(
    *paths: _Path,
    field: str = "kd",
    by: Optional[str] = None,
    radius: Optional[float] = None,
    control: Optional[int] = None,
) -> Dict[str, Any]:
    """``albedo compare``'s report: agreement of scans of the same surfaces.

    >>> r = albedo.compare("s1_kd.ply", "s2_kd.ply", control=20)
    >>> r["pairs"][0]["field"]["median_abs_log_diff"]
    """

def roc(
    score: npt.ArrayLike,
    truth: npt.ArrayLike,
    positive: Sequence[int],
    negative: Optional[Sequence[int]] = None,
) -> Dict[str, Any]:
    """AUC and the operating points (Youden's J, the paper's rule) of a score."""

def simulate(
    output: _Path,
    *,
    preset: Optional[str] = None,
    scene: Optional[_Path] = None,
    seed: Optional[int] = None,
) -> Dict[str, Any]:
    """A simulated scan (a scene file or a preset) written to ``output``."""

def survey_samples(
    path: _Path,
    *,
    format: Optional[str] = None,
    intensity_field: Optional[str] = None,
    origin: Optional[Tuple[float, float, float]] = None,
    k_normals: Optional[int] = None,
) -> Dict[str, Any]:
    """A cluster's map step: one input's patched points for a joint self-calibration."""

def survey_solve(
    samples: Sequence[Dict[str, Any]],
    calibration: _Path,
    *,
    per_ring: bool = False,
    no_per_ring: bool = False,
) -> Dict[str, Any]:
    """A cluster's reduce step: ties and one solve, written to ``calibration``."""

def survey_apply(
    path: _Path,
    out_dir: _Path,
    *,
    calibration: Optional[_Path] = None,
    origin: Optional[Tuple[float, float, float]] = None,
    k_normals: Optional[int] = None,
    k: int = 20,
    model: str = "blinn-phong",
    shape: Optional[float] = None,
    grazing_limit: float = 80.0,
    to: Optional[str] = None,
    curves: Optional[Sequence[Dict[str, Any]]] = None,
    assigned: Optional[npt.NDArray[np.uint16]] = None,
) -> List[Dict[str, Any]]:
    """A cluster's last map step: one input's k_d map written to ``out_dir/<stem>.<ext>``
    (with ``model="auto"``, under ``curves`` and this input's ``assigned`` share of
    ``survey_pooled_curves``, if given)."""

def survey_curve_samples(
    path: _Path,
    *,
    calibration: Optional[_Path] = None,
    origin: Optional[Tuple[float, float, float]] = None,
    k_normals: Optional[int] = None,
    k: int = 20,
    shape: Optional[float] = None,
    grazing_limit: float = 80.0,
) -> Dict[str, Any]:
    """A cluster's map step of ``model="auto"`` over several inputs: one input's first
    k_d map's samples for the pooled curve search (x y z kd kd_stderr range theta ratio)."""

def survey_pooled_curves(samples: Sequence[Dict[str, Any]]) -> Dict[str, Any]:
    """The reduce step: the scene's curves over all inputs pooled,
    ``{"curves": [...], "assigned": [uint16 array per input]}``."""

def survey(
    paths: Sequence[_Path],
    out_dir: _Path,
    *,
    self_calibrate: bool = False,
    calibration: Optional[_Path] = None,
    origin: Optional[Tuple[float, float, float]] = None,
    origins: Optional[Sequence[Tuple[float, float, float]]] = None,
    k: int = 20,
    k_normals: Optional[int] = None,
    model: Optional[str] = None,
    shape: Optional[float] = None,
    grazing_limit: float = 80.0,
    to: Optional[str] = None,
    by: Optional[str] = None,
    per_ring: bool = False,
    no_per_ring: bool = False,
    range_smoothness: Optional[float] = None,
    jet: Optional[bool] = None,
    no_halos: bool = False,
) -> Dict[str, Any]:
    """``albedo reflectance IN1 IN2 ... --out-dir DIR`` in this process: each input
    written to ``out_dir/<stem>.<ext>``; with ``self_calibrate=True`` one calibration
    for all (``out_dir/calibration.toml``), and ``model="auto"`` unless a model is given.

    >>> r = albedo.survey(["s1.ply", "s2.ply"], "kd/", self_calibrate=True)
    >>> r["joint"], [s["with_kd"] for s in r["inputs"]]
    """
