"""Transfer-function presets: files that carry a transfer function from one data set to another.

A preset (``bivar-tf-preset/1``) is a JSON object::

    {"format": "bivar-tf-preset/1", "name": "Soft shells", "description": "...",
     "transfer_function": {"format": "bivar-tf/1", ...}}

whose transfer function is written in *data units*: s in [0, 1] across the
data's s range, g in [0, 1] from 0 to the data's g scale (the 99.5th
percentile of g, as the histogram's axis), and ``unit_distance`` as a
fraction of the mesh's bounding-box diagonal. `apply_preset` maps it onto a
mesh's ranges (every position and width along s and g, each widget type by
its own fields); `make_preset` does the inverse, so a transfer function
tuned on one mesh can be saved and reused on another. Opacities are kept:
with the unit distance scaled to the mesh, a preset looks alike on a small
and on a large mesh.

The shipped presets are the package's ``presets/*.json`` (`shipped_presets`);
users keep theirs in any folder (Blender: its user preset folder).
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.documents import MAX_DOCUMENT_BYTES, parse_json_bytes, shown
from ..core.errors import TransferFunctionError
from ..core.transfer import TransferFunction, parse_transfer_function
from .inputs import read_input_bytes
from .output import check_output, write_output

PRESET_FORMAT = "bivar-tf-preset/1"
#: The g percentile that is a data set's g scale (the histogram's default g axis, `bivar histogram`).
G_PERCENTILE = 99.5

# How each widget field maps between data units and the data's own values:
# "s"/"g" a position along that axis, "ds"/"dg" a width along it (a pair: one per component).
_FIELDS = {"s": ("s", "s"), "g": ("g", "g"), "top": ("s", "s"), "peak": "s", "center": ("s", "g"),
           "sigma": ("ds", "dg"), "period": "ds", "phase": "s", "half_width": "ds"}


@dataclass(frozen=True)
class DataRanges:
    """What a preset is relative to: the s range, the g scale and the mesh's size."""

    s: tuple
    g_scale: float
    diagonal: float

    @classmethod
    def of(cls, mesh) -> "DataRanges":
        used = np.unique(mesh.tets[~mesh.degenerate]) if mesh.n_tets else np.arange(mesh.n_points)
        s, g = mesh.scalar[used], mesh.gmag[used]
        if len(s) == 0:
            raise TransferFunctionError("preset: the mesh has no cell with a volume to take the data's ranges from")
        g_scale = float(np.percentile(g, G_PERCENTILE)) or float(g.max()) or 1.0
        lo, hi = float(s.min()), float(s.max())
        return cls((lo, hi if hi > lo else lo + 1.0), g_scale, mesh.bbox_diagonal or 1.0)

    def to_data(self, kind: str, x: float) -> float:
        s_lo, s_hi = self.s
        return {"s": s_lo + x * (s_hi - s_lo), "ds": x * (s_hi - s_lo), "g": x * self.g_scale,
                "dg": x * self.g_scale}[kind]

    def to_units(self, kind: str, v: float) -> float:
        s_lo, s_hi = self.s
        return {"s": (v - s_lo) / (s_hi - s_lo), "ds": v / (s_hi - s_lo), "g": v / self.g_scale,
                "dg": v / self.g_scale}[kind]


def _mapped(tf_dict: dict, convert) -> dict:
    """A copy of a `bivar-tf/1` dict with every s/g position and width passed through ``convert``."""
    out = json.loads(json.dumps(tf_dict))
    for widget in out.get("widgets", []):
        for name, kind in _FIELDS.items():
            if name in widget and widget[name] is not None:
                if isinstance(kind, tuple):
                    widget[name] = [convert(k, v) for k, v in zip(kind, widget[name])]
                else:
                    widget[name] = convert(kind, widget[name])
        if "color_ramp" in widget:   # the colour's knots are positions along s
            widget["color_ramp"]["s"] = [convert("s", v) for v in widget["color_ramp"]["s"]]
    if "transfer1d" in out:
        out["transfer1d"]["s"] = [convert("s", v) for v in out["transfer1d"]["s"]]
    return out


def apply_preset(preset: dict, ranges: DataRanges) -> TransferFunction:
    """The preset's transfer function on data with these ranges."""
    doc = _mapped(parse_preset(preset)["transfer_function"], ranges.to_data)
    doc["unit_distance"] = doc.get("unit_distance", 1.0) * ranges.diagonal
    return parse_transfer_function(doc)


def make_preset(tf: TransferFunction, ranges: DataRanges, name: str, description: str = "") -> dict:
    """A preset of ``tf``, tuned on data with these ranges (the inverse of `apply_preset`)."""
    doc = _mapped(tf.to_dict(), ranges.to_units)
    doc["unit_distance"] = tf.unit_distance / ranges.diagonal
    return parse_preset({"format": PRESET_FORMAT, "name": name, "description": description,
                         "transfer_function": doc})


def parse_preset(data) -> dict:
    """Check a preset document (its transfer function too, in data units); return it."""
    if not isinstance(data, dict):
        raise TransferFunctionError(f"preset: the document must be a JSON object, got {shown(data)}")
    if data.get("format") != PRESET_FORMAT:
        raise TransferFunctionError(f"preset format: must be {PRESET_FORMAT!r}, got {shown(data.get('format'))}")
    unknown = sorted(set(data) - {"format", "name", "description", "transfer_function"})
    if unknown:
        raise TransferFunctionError(f"preset: unknown field(s) {', '.join(unknown)}")
    for key in ("name", "description"):
        if not isinstance(data.get(key, ""), str):
            raise TransferFunctionError(f"preset {key}: must be a string, got {shown(data[key])}")
    if not data.get("name"):
        raise TransferFunctionError("preset: missing field 'name'")
    try:
        parse_transfer_function(data.get("transfer_function"))
    except TransferFunctionError as error:
        raise TransferFunctionError(f"preset {data['name']!r} transfer_function: {error}") from None
    return data


def read_preset(path) -> dict:
    """A preset file, checked (errors name the file)."""
    path = Path(path)
    raw = read_input_bytes(path, TransferFunctionError, "preset file", MAX_DOCUMENT_BYTES)
    try:
        return parse_preset(parse_json_bytes(raw, TransferFunctionError, str(path)))
    except TransferFunctionError as error:
        message = str(error)
        raise TransferFunctionError(message if message.startswith(str(path)) else f"{path}: {message}") from None


def save_preset(preset: dict, path) -> Path:
    """Write a preset (checked first) as JSON, whole or not at all (`bivar.io.output`)."""
    target = check_output(path, suffixes=(".json",))
    write_output(target, json.dumps(parse_preset(preset), indent=1, allow_nan=False) + "\n")
    return target


def shipped_presets() -> dict:
    """``{name: path}`` of the presets the package ships (``presets/*.json``), in name order."""
    from ..resources import resource_dir
    return list_presets(resource_dir("presets"))


def list_presets(folder) -> dict:
    """``{name: path}`` of the readable presets in a folder (files that are not presets are left out)."""
    found = {}
    folder = Path(folder)
    for path in sorted(folder.glob("*.json")) if folder.is_dir() else []:
        try:
            found.setdefault(read_preset(path)["name"], path)
        except TransferFunctionError:
            continue
    return dict(sorted(found.items()))
