"""albedo: material reflectance (k_d) from LiDAR intensity, from Python.

The same library as the ``albedo`` program: every function runs the
library's pipeline (reading, geometry, self-calibration, the k_d map, ...)
with the GIL released, and returns numpy arrays or plain dicts.

>>> import albedo
>>> cloud = albedo.read("000000.bin")              # a KITTI frame
>>> out = albedo.reflectance(cloud, self_calibrate=True)
>>> out["kd"].shape == (len(cloud),)
True

Errors are :class:`AlbedoError` (``BadInputError`` names the file and the
problem; ``UsageError`` a request that cannot be met); what the program
prints as warnings comes as Python warnings.
"""

from ._albedo import (
    AlbedoError,
    BadInputError,
    Cloud,
    UsageError,
    compare,
    from_arrays,
    normals,
    read,
    reflectance,
    roc,
    segment,
    simulate,
    survey,
    write,
)

__all__ = [
    "AlbedoError",
    "BadInputError",
    "Cloud",
    "UsageError",
    "compare",
    "from_arrays",
    "normals",
    "read",
    "reflectance",
    "roc",
    "segment",
    "simulate",
    "survey",
    "write",
]
