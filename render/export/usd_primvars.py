"""Cache attributes -> USD vertex primvars, with their units written where DCC users look for them.

Each primvar gets the cache's unit in its documentation string and in customData `tallow:unit`.
`temperature_c` is derived: the cache's `temperature` (K) minus 273.15, in °C.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pxr import Sdf, Vt

from pipeline.cache import Manifest
from pipeline.constants import ZERO_CELSIUS

# how a numpy array becomes a Vt array, per (USD value type, numpy dtype it is cast to)
_SCALAR_TYPES = {
    "f": (Sdf.ValueTypeNames.FloatArray, np.float32, Vt.FloatArray),
    "small_int": (Sdf.ValueTypeNames.IntArray, np.int32, Vt.IntArray),
    "int64": (Sdf.ValueTypeNames.Int64Array, np.int64, Vt.Int64Array),
}
_VEC3 = (Sdf.ValueTypeNames.Float3Array, np.float32, Vt.Vec3fArray)

_NOTES = {
    "phase": "phase: 0 solid, 1 liquid (boundary particles, 2, are not exported)",
    "split_level": "times the particle was split (seed eqs. 26-27); 0 = original size",
}


class PrimvarError(ValueError):
    """A primvar the shot asks for that this cache cannot give."""


@dataclass(frozen=True)
class PrimvarPlan:
    """One primvar: its USD name and type, the cache attribute it comes from, unit and doc."""

    name: str
    source: str
    type_name: Sdf.ValueTypeName
    unit: str
    doc: str
    to_vt: Callable[[np.ndarray], object]


def _vt_converter(dtype, vt_type) -> Callable[[np.ndarray], object]:
    def convert(values: np.ndarray):
        return vt_type.FromNumpy(np.ascontiguousarray(values, dtype=dtype))

    return convert


def _usd_type(dtype: np.dtype, shape: tuple[int, ...]):
    if shape == (3,) and dtype.kind == "f":
        return _VEC3
    if shape != ():
        return None
    if dtype.kind == "f":
        return _SCALAR_TYPES["f"]
    if dtype.kind == "b" or (dtype.kind in "iu" and dtype.itemsize <= 2) or (dtype.kind == "i" and dtype.itemsize == 4):
        return _SCALAR_TYPES["small_int"]  # DCCs read int primvars; uchar/short ones much less
    if dtype.kind in "iu":
        return _SCALAR_TYPES["int64"]
    return None


def plan_primvars(names: tuple[str, ...], manifest: Manifest) -> list[PrimvarPlan]:
    """Check the shot's primvar names against the cache and decide each one's USD type."""
    available = {a.name: a for a in manifest.attributes}
    plans = []
    for name in names:
        if name == "temperature_c":
            if "temperature" not in available:
                raise PrimvarError("[export.usd].primvars: temperature_c needs the cache attribute 'temperature'")
            offset = np.float32(ZERO_CELSIUS)
            plans.append(
                PrimvarPlan(
                    name,
                    "temperature",
                    Sdf.ValueTypeNames.FloatArray,
                    "°C",
                    "temperature in degrees Celsius (°C) = primvars:temperature (K) - 273.15",
                    lambda t, offset=offset: Vt.FloatArray.FromNumpy(
                        np.ascontiguousarray(t, dtype=np.float32) - offset
                    ),
                )
            )
            continue
        if name not in available:
            raise PrimvarError(
                f"[export.usd].primvars: {name!r} is not a cache attribute; "
                f"expected one of {sorted(available) + ['temperature_c']}"
            )
        attr = available[name]
        usd = _usd_type(np.dtype(attr.dtype), attr.shape)
        if usd is None:
            raise PrimvarError(
                f"[export.usd].primvars: {name!r} ({attr.dtype}{list(attr.shape)}) has no USD "
                "vertex primvar type; scalars and 3-vectors only"
            )
        type_name, dtype, vt_type = usd
        doc = f"{attr.description} [{attr.unit}]"
        if name == "temperature":
            doc = "temperature in kelvin (K); primvars:temperature_c holds degrees Celsius"
        elif name in _NOTES:
            doc = _NOTES[name]
        plans.append(PrimvarPlan(name, name, type_name, attr.unit, doc, _vt_converter(dtype, vt_type)))
    return plans
