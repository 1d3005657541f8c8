"""The tetrahedral data inside the .blend, and the proxy surface users select.

Layout 1, stored in ``mesh.bivar_tets`` (see `props.BivarTetData`) as ID
property arrays: ``points`` (3n float64), ``tets`` (4m int32), ``scalar``,
``gmag`` (n float64), ``gradient`` (3n float64). ID property arrays are
doubles and 32-bit ints, so the values come back bit for bit; the degenerate
mask is recomputed from points and tets (the same function, the same
answer). The mesh itself holds only the boundary triangles, in the object's
local frame, so the volume follows the object's transform.

Arrays read back are copies: ID memory is freed by undo and file loads, and
a numpy view of it would dangle.
"""
import numpy as np

LAYOUT = 1
_KEYS = ("points", "tets", "scalar", "gmag", "gradient")
_cache = {}  # (mesh session_uid, revision) -> TetMesh


def boundary_triangles(tets: np.ndarray) -> np.ndarray:
    """Outward-oriented boundary faces of positively oriented tets, (f, 3) int64.

    A face is on the boundary when exactly one tet has it. For a tet
    ``(p0, p1, p2, p3)`` of positive volume the outward faces are
    ``(0, 2, 1), (0, 1, 3), (1, 2, 3), (0, 3, 2)``.
    """
    from ..core.tetrahedralize import _row_keys
    tets = np.asarray(tets, dtype=np.int64)
    faces = tets[:, [[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]]].reshape(-1, 3)
    _, inverse, counts = np.unique(_row_keys(np.sort(faces, axis=1)), return_inverse=True,
                                   return_counts=True)
    return faces[counts[inverse] == 1]


def fill_proxy(me, mesh) -> None:
    """Give the (empty) Blender mesh `me` the boundary surface of `mesh`."""
    faces = boundary_triangles(mesh.tets)
    used, local = np.unique(faces, return_inverse=True)
    # foreach_set takes flat sequences: numpy 2 shapes the inverse like `faces`, 1.26 flat.
    me.vertices.add(len(used))
    me.vertices.foreach_set("co", mesh.points[used].astype(np.float32).ravel())
    me.loops.add(faces.size)
    me.loops.foreach_set("vertex_index", local.astype(np.int32).ravel())
    me.polygons.add(len(faces))
    me.polygons.foreach_set("loop_start", np.arange(0, faces.size, 3, dtype=np.int32))
    me.update()


def store(me, mesh, *, source: str = "", keep: bool = False) -> None:
    """Write the tetrahedral data of `mesh` (a TetMesh) into the Blender mesh `me`.

    With `keep`, `load` gives back `mesh` itself for this data (no copy out of the ID arrays, no second
    degeneracy test): a time series' step, whose prepared cells are matched to the mesh object.
    """
    if mesh.n_points >= 2 ** 31:
        raise ValueError("more than 2^31 points cannot be stored as 32-bit indices")
    data = me.bivar_tets
    data["points"] = np.ascontiguousarray(mesh.points, dtype=np.float64).ravel()
    data["tets"] = np.ascontiguousarray(mesh.tets, dtype=np.int32).ravel()
    data["scalar"] = np.ascontiguousarray(mesh.scalar, dtype=np.float64)
    data["gmag"] = np.ascontiguousarray(mesh.gmag, dtype=np.float64)
    data["gradient"] = np.ascontiguousarray(mesh.gradient, dtype=np.float64).ravel()
    data.version = LAYOUT
    data.revision += 1
    data.n_points, data.n_tets, data.n_degenerate = mesh.n_points, mesh.n_tets, mesh.n_degenerate
    data.scalar_name = mesh.scalar_name
    gname = next((n.split("'")[1] for n in mesh.notes if n.startswith("gradient magnitude g taken")), "")
    data.gmag_name = gname
    data.source = source
    data.notes = "\n".join(mesh.notes)
    if keep:
        for stale in [k for k in _cache if k[0] == me.session_uid]:
            del _cache[stale]
        _cache[(me.session_uid, data.revision, me.name_full)] = mesh


def has_data(me) -> bool:
    return me is not None and getattr(me, "bivar_tets", None) is not None and \
        me.bivar_tets.version >= 1 and all(k in me.bivar_tets for k in _KEYS)


def load(me):
    """The TetMesh stored in `me` (cached until the data changes), or None.

    Raises
    ------
    ValueError
        For a layout this version does not know (a newer add-on wrote it).
    """
    if not has_data(me):
        return None
    data = me.bivar_tets
    if data.version > LAYOUT:
        raise ValueError(f"mesh {me.name!r} holds bivar data layout {data.version}; this add-on "
                         f"reads up to {LAYOUT}: update the add-on")
    key = (me.session_uid, data.revision, me.name_full)
    hit = _cache.get(key)
    if hit is not None:
        return hit
    from ..core.mesh import TetMesh, degenerate_mask
    points = np.array(data["points"], dtype=np.float64).reshape(-1, 3)
    tets = np.array(data["tets"], dtype=np.int64).reshape(-1, 4)
    mesh = TetMesh(points=points, tets=tets,
                   scalar=np.array(data["scalar"], dtype=np.float64),
                   scalar_name=data.scalar_name,
                   gradient=np.array(data["gradient"], dtype=np.float64).reshape(-1, 3),
                   gmag=np.array(data["gmag"], dtype=np.float64),
                   degenerate=degenerate_mask(points, tets),
                   notes=data.notes.split("\n") if data.notes else [])
    for stale in [k for k in _cache if k[0] == key[0]]:
        del _cache[stale]
    _cache[key] = mesh
    return mesh


def load_object(obj):
    """The TetMesh of a volume object (None for other objects)."""
    if obj is None or obj.type != "MESH" or not obj.bivar.is_volume:
        return None
    return load(obj.data)


def clear_cache() -> None:
    _cache.clear()
