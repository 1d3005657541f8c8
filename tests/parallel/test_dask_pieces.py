"""Partitioned input straight to bricks (bivar.parallel.pieces): the pieces of a .pvtu and the blocks
of a .vtm, each read by one worker process and re-bricked there, give the one-process image of the
whole file within BRICK_TOLERANCE, also where the pieces' boxes overlap everywhere (cells dealt out
in turn), with ghost cells, and for hexahedra split along the minimum-index diagonals."""
import numpy as np
import pytest

import series_samples as ss
from bivar.core.bricks import BRICK_TOLERANCE
from bivar.core.camera import camera_from_dict
from bivar.core.errors import MeshError
from bivar.core.render import render_cpu
from bivar.io.grid import VTK_HEXAHEDRON, RawGrid, structured_hexahedra
from bivar.io.readers import read_mesh
from bivar.io.write_vtu import write_vtu
from bivar.parallel.pieces import piece_entries, render_pieces
from support import make_tf

TF = make_tf([{"type": "gaussian", "center": [0.45, 0.6], "sigma": [0.3, 2.0], "color": [0.9, 0.4, 0.2],
               "opacity": 3.0}], shading={"ambient": 0.6, "diffuse": 0.4}, silhouette={"power": 1.0})
RUN_TIMEOUT = 120
VIEWS = {"perspective": {"position": [4.0, -2.6, 2.2], "fov_y": 40.0},
         "orthographic": {"position": [-2.0, 3.1, -1.4], "ortho_height": 2.4},
         "inside": {"position": [0.62, 0.7, 0.41], "target": [1.9, 0.2, 0.8], "fov_y": 80.0}}


def camera(**view):
    return camera_from_dict({"format": "bivar-camera/1", "target": [1.0, 0.75, 0.5], "up": [0, 0, 1],
                             "width": 40, "height": 30, **view})


def dealt_pieces(grid: RawGrid, n_pieces: int, size: int) -> list:
    """The cells dealt out to the pieces in turn (``cell // 1`` mod n), each piece with its own copy of
    the points its cells use: every piece's box is the whole box."""
    nodes = grid.conn.reshape(-1, size)
    out = []
    for k in range(n_pieces):
        ids = np.flatnonzero(np.arange(len(nodes)) % n_pieces == k)
        used, local = np.unique(nodes[ids].ravel(), return_inverse=True)
        out.append(RawGrid(grid.points[used], grid.types[ids], size * np.arange(len(ids) + 1, dtype=np.int64),
                           local.astype(np.int64), {n: np.asarray(v)[used] for n, v in grid.point_arrays.items()},
                           {n: np.asarray(v)[ids] for n, v in grid.cell_arrays.items()}, grid.active))
    return out


def write_pieces(folder, pieces, name="parts.pvtu"):
    sources = []
    for k, piece in enumerate(pieces):
        write_vtu(piece, folder / f"piece_{k}.vtu")
        sources.append(f"piece_{k}.vtu")
    path = folder / name
    path.write_text(ss.pvtu_text(sources))
    return path


def check_against_whole(client, path, view, bricks=4, **options):
    cam = camera(**view)
    whole = render_cpu(read_mesh(path), TF, cam)
    assert whole[..., 3].max() > 0.2            # the view sees the volume
    image, report = render_pieces(client, path, TF, cam, bricks=bricks, timeout=RUN_TIMEOUT, **options)
    assert image.shape == whole.shape and image.dtype == np.float32
    assert np.abs(image.astype(np.float64) - whole).max() <= BRICK_TOLERANCE
    return report


@pytest.mark.parametrize("name", list(VIEWS))
def test_pieces_whose_boxes_overlap_give_the_whole_image(client, tmp_path, name):
    path = write_pieces(tmp_path, dealt_pieces(ss.tet_grid(0.5, dims=(7, 6, 5)), 3, 4))
    report = check_against_whole(client, path, VIEWS[name])
    assert sorted(r["brick"] for r in report.bricks) == [0, 1, 2, 3]
    assert report.bytes_moved > 40 * 30 * 16 * 3      # the compositing and the re-bricking


def test_pieces_with_ghost_cells(client, tmp_path):
    path = ss.write_pvtu(tmp_path, 0.5, n_pieces=3, ghost=True)
    check_against_whole(client, path, VIEWS["perspective"], bricks=3)


def test_multiblock_of_hexahedra_split_as_the_whole_file_splits_them(client, tmp_path):
    """Hexahedra dealt to two blocks: each block's points are numbered its own way, and only the
    whole file's point order gives the whole file's tetrahedra (minimum-index diagonals)."""
    dims = (6, 5, 4)
    points = ss.box_points(dims)
    hexes = structured_hexahedra(dims)
    # A field that is not linear: another split of a hexahedron gives another image.
    s = points[:, 0] * points[:, 1] + np.sin(2 * points[:, 2])
    grid = RawGrid(points, np.full(len(hexes), VTK_HEXAHEDRON, np.int64), 8 * np.arange(len(hexes) + 1),
                   hexes.ravel().astype(np.int64), {"s": s}, {}, "s")
    for k, block in enumerate(dealt_pieces(grid, 2, 8)):
        write_vtu(block, tmp_path / f"b{k}.vtu")
    path = tmp_path / "m.vtm"
    path.write_text(ss.vtm_text([("solid", [("left", "b0.vtu")]), ("fluid", [("right", "b1.vtu")])]))
    check_against_whole(client, path, VIEWS["perspective"], bricks=2)
    check_against_whole(client, path, VIEWS["orthographic"], bricks=4)


def test_one_brick_of_pieces_is_the_whole_image(client, tmp_path):
    path = write_pieces(tmp_path, dealt_pieces(ss.tet_grid(0.5), 2, 4))
    cam = camera(**VIEWS["perspective"])
    whole = render_cpu(read_mesh(path), TF, cam)
    image, _ = render_pieces(client, path, TF, cam, bricks=1, timeout=RUN_TIMEOUT)
    assert np.abs(image.astype(np.float64) - whole).max() <= 1e-7   # one float32 rounding


def test_piece_entries_refuse_what_is_not_partitioned(tmp_path):
    single = tmp_path / "one.vtu"
    write_vtu(ss.tet_grid(0.0), single)
    with pytest.raises(MeshError, match="bricks from pieces read a .pvtu or a .vtm"):
        piece_entries(single)
    (tmp_path / "outer.vtm").write_text(ss.vtm_text([("inner", [("p", "parts.pvtu")])]))
    ss.write_pvtu(tmp_path, 0.0, n_pieces=2)
    with pytest.raises(MeshError, match="is itself a collection"):
        piece_entries(tmp_path / "outer.vtm")
