"""Shot files: TOML -> validated, frozen spec (numpy, pydantic and the standard library only)."""

from .errors import ShotError, ShotProblem
from .load import LoadedShot, load_shot, material_presets, plane_frame, resolve_material, rotation_matrix, shape_bounds
from .model import Material, Shot

__all__ = [
    "LoadedShot",
    "Material",
    "Shot",
    "ShotError",
    "ShotProblem",
    "load_shot",
    "material_presets",
    "plane_frame",
    "resolve_material",
    "rotation_matrix",
    "shape_bounds",
]
