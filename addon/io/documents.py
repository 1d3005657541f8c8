"""The project's JSON documents as files: `bivar-tf/1` transfer functions and `bivar-camera/1` cameras.

The data model (`bivar.core.transfer`, `bivar.core.camera`) checks and builds
documents already parsed; this module is the file side: a document is read
through `bivar.io.inputs` (a regular file, a size limit, never a FIFO or a
device) and parsed with `bivar.core.documents.parse_json_bytes`'s checks, and
it is written through `bivar.io.output` (checked first, whole or not at all).
"""
from __future__ import annotations

import json
from pathlib import Path

from ..core.camera import Camera, camera_from_dict
from ..core.documents import MAX_DOCUMENT_BYTES, parse_json_bytes
from ..core.errors import CameraError, TransferFunctionError
from ..core.transfer import TransferFunction, parse_transfer_function
from .inputs import read_input_bytes
from .output import check_output, write_output

__all__ = ["read_json_document", "load_transfer_function", "save_transfer_function", "load_camera",
           "save_camera", "document_text"]


def read_json_document(path, error: type, what: str):
    """Read and parse a JSON file; ``what`` names the document in the message ("camera file")."""
    path = Path(path)
    raw = read_input_bytes(path, error, what, MAX_DOCUMENT_BYTES)   # a regular file: never a FIFO or device
    return parse_json_bytes(raw, error, str(path))


def document_text(document) -> str:
    """A transfer function, a camera or their dict as the JSON text bivar writes."""
    data = document.to_dict() if hasattr(document, "to_dict") else document
    return json.dumps(data, indent=1, allow_nan=False) + "\n"


def load_transfer_function(source) -> TransferFunction:
    """A transfer function from a path, a parsed `bivar-tf/1` dict, or a `TransferFunction` (returned as is)."""
    if isinstance(source, TransferFunction):
        return source
    if isinstance(source, dict):
        return parse_transfer_function(source)
    path = Path(source)
    data = read_json_document(path, TransferFunctionError, "transfer function")
    try:
        return parse_transfer_function(data)
    except TransferFunctionError as error:
        raise TransferFunctionError(f"{path}: {error}") from None


def save_transfer_function(tf: TransferFunction, path, *, option: str = "") -> None:
    """Write ``tf`` (or its dict) to ``path`` as `bivar-tf/1` JSON (whole or not at all)."""
    write_output(check_output(path, option=option, suffixes=(".json",)), document_text(tf), option=option)


def load_camera(source) -> Camera:
    """A camera from a path, a parsed `bivar-camera/1` dict, or a `Camera` (returned as is).

    Raises
    ------
    CameraError
        When the file cannot be read or parsed, or the camera is invalid.
    """
    if isinstance(source, Camera):
        return source
    if isinstance(source, dict):
        return camera_from_dict(source)
    path = Path(source)
    data = read_json_document(path, CameraError, "camera file")
    return camera_from_dict(data, source=str(path))


def save_camera(camera: Camera, path, *, option: str = "") -> None:
    """Write ``camera`` to ``path`` as `bivar-camera/1` JSON (whole or not at all)."""
    write_output(check_output(path, option=option, suffixes=(".json",)), document_text(camera), option=option)
