"""Point clouds as input: reading (``read``), normals (``normals``), contacts (``sampling``)."""

from .read import Cloud, check_cloud_points, cloud_kind, read_cloud
from .normals import DEFAULT_NEIGHBORS, OrientedCloud, estimate_normals, prepare_cloud

__all__ = [
    "DEFAULT_NEIGHBORS",
    "Cloud",
    "OrientedCloud",
    "check_cloud_points",
    "cloud_kind",
    "estimate_normals",
    "prepare_cloud",
    "read_cloud",
]
