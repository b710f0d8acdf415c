"""CFD of the carrier's wake (OpenFOAM): case writer, runner and the committed dataset.

Writing a case and reading the dataset need only numpy; running needs OpenFOAM v1912
(`run_wake_cfd`, or `airlaunch wake-cfd`).
"""
from .case import FreeStream, MeshSettings, MESHES, write_flow_case, write_mesh_case
from .dataset import DATASET_PATH, WakeDataset, grid_axes, load_wake_dataset
from .geometry import CarrierGeometry, GeometryError, surfaces, validate_geometry
from .openfoam import OpenFOAMError
from .run import DEFAULT_ANGLES_DEG, run_wake_cfd

__all__ = ["CarrierGeometry", "GeometryError", "validate_geometry", "surfaces", "FreeStream",
           "MeshSettings", "MESHES", "write_mesh_case", "write_flow_case", "WakeDataset",
           "load_wake_dataset", "grid_axes", "DATASET_PATH", "OpenFOAMError", "run_wake_cfd",
           "DEFAULT_ANGLES_DEG"]
