"""Viewport drawing: a ``SpaceView3D`` POST_VIEW draw handler running the bivar pass.

Every visible volume object is drawn after the scene's opaque geometry,
straight into the viewport's framebuffer with premultiplied blending, so the
volume is composited over the scene. The scene's depth buffer is read once per
redraw (a CPU round trip: no API samples the viewport's depth in a shader) and
uploaded as a texture; each ray then ends at the scene's surface, so opaque
objects in front of the volume hide it and objects inside it cut the rays
short where they are, not at cell granularity.

The handler never blocks Blender for long (`ProgressiveView`): a redraw
where nothing changed shows the last image again; a change shows a
low-resolution preview at once, and the following redraws (asked for by a
timer) replace it with full-resolution tiles of the exact image, a time
budget's worth per redraw. What a change rebuilds is the frame planner's
policy (`bivar.plan.planner`): a view change re-sorts, a widget range
re-culls, a colour or an object transform only refills the uniform block.
Edits reach the viewport through `handlers.listeners`, which tag the 3D views
for a redraw.

Headless tests and `benchmarks/bench_viewport.py` cannot run the handler
itself (there is no window); they call `ProgressiveView.redraw` and
`draw_view` on an offscreen with given matrices.
"""
from __future__ import annotations

import time

import bpy

from . import volumes

_handle = None
_errors_shown: set = set()


def _volumes(depsgraph, view):
    """The visible volumes (`volumes.Volume`) that have a transfer-function tree, farthest first."""
    return volumes.far_to_near([v for v in volumes.instances(depsgraph) if v.original.bivar.tree is not None], view)


def _report(original, error):
    key = (original.name_full, str(error))
    if key not in _errors_shown:
        _errors_shown.add(key)
        print(f"bivar: cannot draw {original.name!r}: {error}")
    volumes.record(original, error=str(error))


def _scene_view(view_matrix, window_matrix, width, height, depth):
    import gpu
    import numpy as np

    from ..plan import View
    view = View.from_matrices(view_matrix, window_matrix, width, height, depth=depth)
    if depth:
        buffer = gpu.types.Buffer("FLOAT", width * height)
        gpu.state.active_framebuffer_get().read_depth(0, 0, width, height, data=buffer)
        view.scene_depth = np.asarray(buffer).reshape(height, width).copy()
    return view


def draw_view(depsgraph, view_matrix, window_matrix, width: int, height: int, *, depth: bool = True) -> dict:
    """Draw every volume of `depsgraph` into the bound framebuffer at full resolution; {object name: stats}.

    `view_matrix` and `window_matrix` as in ``RegionView3D`` (world to view,
    view to clip); with `depth` the rays end at the bound depth buffer's surface.
    """
    from . import handlers
    from ..plan import FrameStats
    view = _scene_view(view_matrix, window_matrix, width, height, depth)
    out = {}
    for volume in _volumes(depsgraph, view):
        original = volume.original
        clock = time.perf_counter()
        stats = FrameStats()
        try:
            tf = handlers.transfer_function(original.bivar.tree)
            volume.drawer().draw(tf, view, mode=original.bivar.mode, n_parts=original.bivar.segments,
                                 model=volume.matrix, stats=stats, method=original.bivar.method)
        except Exception as error:  # a broken tree must not break the viewport's drawing
            _report(original, error)
            continue
        entry = {"cells_drawn": stats.cells_drawn, "cells_culled": stats.cells_culled,
                 "frame_ms": 1e3 * (time.perf_counter() - clock), "resorted": stats.resorted,
                 "reuploaded": stats.reuploaded, "where": "viewport", "method": stats.method,
                 "method_reason": stats.method_reason}
        volumes.record(original, **entry)
        out[original.name_full] = entry
    return out


def prepare_first_draw(objects) -> None:
    """Ready the ray path for the volumes' first viewport preview while an import is under way (the user
    waits for it anyway): the tables go up, the programs compile and draw a small frame
    (`GPUPass.prepare_first_frame`), so that the first redraw draws the preview at once.

    The programs depend on the projection: this prepares one for each projection (perspective,
    orthographic) that the open 3D views show, as the draw handler draws (scene depth, the rows' counts),
    through a camera that sees the whole volume. Nothing happens where this process cannot draw, or for
    a volume whose Method is PT; any failure leaves the work to the first draw, which names what fails.
    """
    from . import handlers
    from .gpu_pass import can_draw
    projections = {area.spaces.active.region_3d.is_perspective
                   for window in bpy.context.window_manager.windows for area in window.screen.areas
                   if area.type == "VIEW_3D"}
    wanted = {obj.name_full for obj in objects if obj.bivar.method != "pt" and obj.bivar.tree is not None}
    if not projections or not wanted or not can_draw():
        return
    for volume in volumes.instances(bpy.context.evaluated_depsgraph_get()):
        settings = volume.original.bivar
        if volume.name not in wanted:
            continue
        try:
            tf = handlers.transfer_function(settings.tree)
            for perspective in projections:   # at the first preview's size (ProgressiveView.PREVIEW_PIXELS)
                volume.drawer().prepare_first_frame(tf, _view_of(volume, perspective, 96, 54),
                                                    method=settings.method, mode=settings.mode,
                                                    model=volume.matrix, n_parts=settings.segments, row_report=True)
        except Exception:   # an early start only
            pass


def _view_of(volume, perspective: bool, width: int, height: int):
    """A `View` of `width` x `height` pixels that frames the whole volume (`fit_camera`), with a scene depth
    at the far plane, as `_scene_view` gives the draw handler (a window depth buffer's rows)."""
    import numpy as np

    from ..core.camera import fit_camera
    from ..plan import View
    lo, hi = volume.mesh.points.min(axis=0), volume.mesh.points.max(axis=0)
    corners = np.array([[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    world = (corners @ volume.matrix.T)[:, :3]
    view = View.from_camera(fit_camera(world, width, height, ortho=not perspective))
    forward, right, up = view.basis()
    V = np.eye(4)
    V[0, :3], V[1, :3], V[2, :3] = right, up, -forward
    V[:3, 3] = -V[:3, :3] @ view.position
    depth = (world - view.position) @ forward
    near, far = max(0.5 * float(depth.min()), 1e-3 * float(np.ptp(depth)) or 1e-6), 2.0 * float(depth.max())
    # The z and w rows of the projection (OpenGL's; x and y do not enter the depth).
    if perspective:
        zw = np.array([[0.0, 0.0, (far + near) / (near - far), 2.0 * far * near / (near - far)], [0, 0, -1.0, 0]])
    else:
        zw = np.array([[0.0, 0.0, -2.0 / (far - near), -(far + near) / (far - near)], [0, 0, 0, 1.0]])
    view.clip_rows = zw @ V
    view.scene_depth = np.ones((height, width), np.float32)
    return view


class ProgressiveView:
    """One 3D view's volume image: reused while nothing changes, previewed then refined after a change.

    `redraw` is what the draw handler calls on every redraw of the view:

    - nothing changed (view, region size, scene depth, objects' transforms,
      transfer functions, modes): the last image is drawn again, no pass runs;
    - something changed: the volumes are drawn at a reduced resolution and
      shown enlarged, with the last visibility order while the view has
      turned less than `bivar.plan.planner.PREVIEW_TURN` degrees;
    - the redraws after it refine: full-resolution tiles (full-width bands)
      of the exact image replace the preview, as many as fit in `budget`
      seconds per redraw (at least one), until the image is complete.

    Sizes follow what the volumes cost here. Where every volume drew on the
    ray path, a pass's time is a fixed part plus one per ray, and a ray that
    meets the volume costs far more than one that misses it (the Blunt Fin at
    1280x720: 8 rows through the fin 70-130 ms, 64 rows above it 25 ms). So:

    - the next preview takes the pixels that draw in `PREVIEW_MS` by the line
      fitted to this view's last previews (`_PassTimes`), at most 1.5x the
      last one's;
    - the preview is also the map of the tiles' cost: the walk counts each
      row's cell visits and integrated segments (``FrameStats.row_steps``),
      a pass costs a fixed part, a rate per visit and one per segment
      (`_TileCosts`, fitted to the view's preview and tiles), and
      the next tile takes the rows predicted to draw in `TILE_SHARE` of the
      budget left by the rest of a redraw (the scene walk and the drawing,
      about 5 ms at 1280x720 and 10 ms at 1920x1080; a multiple of
      `TILE_ROW_STEP` rows; the first after a preview, which gives the fit
      its second pass, no more than `TILE_PIXELS`' rows); a redraw starts
      another tile only if the redraw would still end within the budget.

    Projected tetrahedra cost a floor per visible cell whatever the pixels, so
    with them the sizes stay `PREVIEW_PIXELS` and `TILE_PIXELS`, as they do
    with `PREVIEW_MS` or `TILE_SHARE` None.

    The first redraw of a volume on the ray path uploads its tables, in parts (the geometry, then the
    fields), then compiles the frame's programs, uploads its culling mask and draws a tiny frame with
    them, a redraw each, before its preview ("preparing"; the last image stays up meanwhile). After an
    import (`prepare_first_draw`) all of that is done: the first redraw draws the preview.

    ``state`` after a redraw is "cached", "preparing", "preview", "refining" or "complete";
    while it is "preparing", "preview" or "refining" the handler asks for another redraw.
    """

    PREVIEW_PIXELS = 96 * 54
    TILE_PIXELS = 16 * 1024   # about 150 ms per PT tile for the Blunt Fin on llvmpipe (64k: 300 ms)
    #: The passes' milliseconds a ray preview aims at (the redraw adds the depth read and the blit).
    PREVIEW_MS = 60.0
    #: The share of the budget one ray tile aims at (one more starts only if it fits the budget).
    TILE_SHARE = 0.75
    MIN_PREVIEW_PIXELS = 64 * 36
    #: At most this many pixels a ray tile: rays that meet no volume cost more than the fit's weight gives
    #: them (216 empty rows of 1920 took 205 ms, predicted 53).
    TILE_MAX_PIXELS = 160 * 1024
    TILE_ROW_STEP = 8

    def __init__(self, budget: float = 0.1):
        self.budget = budget
        self.key = None
        self.state = "empty"
        self.rows_left = 0      # rows from the bottom not refined yet
        self._tile_rows = 0     # rows of the next tile
        self._times = _PassTimes()
        self._rays = False      # whether every volume of the last pass drew on the ray path
        self._paths = {}        # object name -> the path auto took for the view's preview: its tiles' too
        self._steps = None      # the last pass's (rows, 2) cell visits and segments (`_render`)
        self._rows = None       # per image row (top first): `_TileCosts` features from the preview
        self._costs = None      # `_TileCosts` of the view's preview and tiles
        # What is shown, bottom to top: [preview (numpy (h, w, 4), top row first), its factor (a preview pixel is
        # factor x factor region pixels; 1: the region's size), its first row from the bottom], then the
        # exact tiles (factor 1) over the rows the preview no longer shows. Each is uploaded once (`_show`): the
        # preview as `_preview_texture`, the tiles drawn into the region-sized `_tiles` (`_tiles_drawn` of them).
        self.pieces = []
        self._preview_texture = None
        self._tiles = None
        self._tiles_drawn = 0
        self._overhead = 0.0    # seconds of the last refining redraw besides its tiles (depth, scene, show)
        self.size = None        # (width, height) of the region
        self._keep = None       # transfer functions in the key (ids stay unique while held)
        self._quick_key = None  # matrices, size and scene key of the last redraw
        self._view = None       # its `View`, with the scene's depth, and a checksum of that depth
        self._depth_key = None

    def _key(self, view, found, tfs):
        # The stored data's revision: a time series' new step (or any new tetrahedra) is drawn anew.
        objects = tuple((v.name, v.matrix.tobytes(), id(tf), v.original.bivar.mode, v.original.bivar.segments,
                         v.original.bivar.method, v.original.data.bivar_tets.revision) for v, tf in zip(found, tfs))
        return (view.key(), view.proj, view.width, view.height, self._depth_key, objects)

    def _render(self, view, found, tfs, preview=False):
        """Composite of every volume for `view` (its region), back to front."""
        import numpy as np

        from ..plan import FrameStats
        _, _, w, h = view.rect
        images = [np.zeros((h, w, 4), np.float32)]
        self._rays = True
        self._steps = np.zeros((h, 2))   # the volumes' cell visits and segments per row
        for volume, tf in zip(found, tfs):
            if tf is None:
                continue
            original = volume.original
            stats = FrameStats()
            # A refinement tile takes the path auto took for the view's preview: the choice once a view (its
            # features cost 5-10 ms a pass on the Blunt Fin, with a cost model), one path for the whole image.
            method = original.bivar.method
            inherited = not preview and method == "auto" and original.name_full in self._paths
            if inherited:
                method = self._paths[original.name_full]
            try:
                images.append(volume.drawer().render(tf, view, mode=original.bivar.mode,
                                                     n_parts=original.bivar.segments, model=volume.matrix,
                                                     preview=preview, stats=stats, method=method,
                                                     row_report=True))
            except Exception as error:
                _report(original, error)
                continue
            if preview:
                self._paths[original.name_full] = stats.method
            if preview or not inherited and (stats.cells_visited or stats.instances):
                # (not a tile beside the volume, nor one on the preview's path: the reason is the preview's)
                volumes.update_record(original, method=stats.method, method_reason=stats.method_reason)
            self._rays = self._rays and stats.method == "rays"
            if stats.row_steps is not None:
                self._steps += stats.row_steps
        return volumes.composite(images)

    def redraw(self, depsgraph, view_matrix, window_matrix, width: int, height: int, *, depth: bool = True,
               scene_key=None) -> dict:
        """Update and draw the view's image into the bound framebuffer.

        `scene_key` (the draw handler passes the depsgraph update count and
        the shading settings) lets a redraw of an unchanged image, complete
        or refining, skip reading the scene's depth; without it the depth is
        read and compared every time. Returns {"state", "ms", "tiles_left",
        "split_ms"}: the split is the scene's depth read, the scene walk, the
        passes and the blit.
        """
        import zlib

        import numpy as np

        from . import handlers
        import gpu
        clock = time.perf_counter()
        split = {}
        target = gpu.state.active_framebuffer_get()   # offscreen passes below leave another one bound
        quick = (np.asarray(view_matrix, float).tobytes(), np.asarray(window_matrix, float).tobytes(),
                 width, height, depth, scene_key)
        if scene_key is not None and quick == self._quick_key and self.state in ("complete", "cached"):
            self.state = "cached"
            with target.bind():
                self._show()
            return {"state": "cached", "ms": 1e3 * (time.perf_counter() - clock), "tiles_left": 0,
                    "split_ms": {"depth": 0.0, "scene": 0.0, "passes": 0.0,
                                 "show": 1e3 * (time.perf_counter() - clock)}}
        split["depth"] = 0.0
        if not (scene_key is not None and quick == self._quick_key and self.state in ("preview", "refining")):
            # Refining with nothing changed, the scene's depth is the last redraw's (16 ms at 1920x1080).
            self._view = _scene_view(view_matrix, window_matrix, width, height, depth)
            self._depth_key = (zlib.crc32(self._view.scene_depth.tobytes())
                               if self._view.scene_depth is not None else None)
            split["depth"] = time.perf_counter() - clock
        self._quick_key = quick
        view = self._view
        found = _volumes(depsgraph, view)
        tfs = []
        for volume in found:
            try:
                tfs.append(handlers.transfer_function(volume.original.bivar.tree))
            except Exception as error:
                _report(volume.original, error)
                tfs.append(None)
        key = self._key(view, found, tfs)
        split["scene"] = time.perf_counter() - clock - split["depth"]
        passes = time.perf_counter()
        if key != self.key:
            pixels = self.PREVIEW_PIXELS
            if self.PREVIEW_MS is not None and self._times.known:   # at most 1.5x the last: the fit extrapolates
                pixels = max(self.MIN_PREVIEW_PIXELS, min(self._times.pixels_in(self.PREVIEW_MS),
                                                          1.5 * self._times.samples[-1][0]))
            factor = max(1, int(np.ceil(np.sqrt(width * height / pixels))))
            scaled = view.scaled(factor)
        if key != self.key and self._uploading(scaled if factor > 1 else view, found, tfs):
            self.state = "preparing"   # the last image stays; the preview comes with the next redraw
        elif key != self.key:
            preview = self._render(scaled, found, tfs, preview=True)
            seconds = time.perf_counter() - passes
            # Shown as it is, each pixel factor x factor on the screen (`_show`), under the tiles that come.
            self.pieces, self.size = [(preview, factor, 0)], (width, height)
            self._new_image()
            if self._rays:
                self._times.add(scaled.rect[2] * scaled.rect[3], 1e3 * seconds)
                rows = _TileCosts.features(self._steps, scaled.rect[2])
                self._costs = _TileCosts()
                self._costs.add(rows.sum(axis=0), 1e3 * seconds)
                # Full resolution: a preview row stands for `factor` rows of width / its width rays each, and
                # for as many as the dearer of its neighbours' where that is more: the rows it stands for lie
                # up to a preview row from the rays it drew (a tile of 72 rows of 1920 at the Blunt Fin's edge
                # was predicted 61 ms from its own preview rows alone, and took 187).
                padded = np.pad(rows, ((1, 1), (0, 0)), mode="edge")
                widened = np.maximum.reduce([padded[:-2], padded[1:-1], padded[2:]])
                self._rows = np.repeat(widened, factor, axis=0)[:height] * (width / scaled.rect[2])
            else:   # projected tetrahedra (or nothing): fixed sizes, the rays' times forgotten
                self._times, self._rows, self._costs = _PassTimes(), None, None
            self.rows_left = height
            self._tile_rows = self._next_tile_rows(width, height)
            self.key, self._keep, self.state = key, tfs, "preview" if factor > 1 else "refining"
            if factor == 1:
                self.pieces = [(self._render(view, found, tfs), 1, 0)]
                self._new_image()
                self.rows_left, self.state = 0, "complete"
        elif self.rows_left:
            start = time.perf_counter()
            while self.rows_left:   # at least one tile per redraw (top first), another only if one more fits
                tile = time.perf_counter()
                h = min(self._tile_rows, self.rows_left)
                y0 = self.rows_left - h
                self.pieces.append((self._render(view.tile(0, y0, width, h), found, tfs), 1, y0))
                now = time.perf_counter()
                if self._rows is not None and self._rays:   # the tile's own counts (a PT tile has none)
                    self._costs.add(_TileCosts.features(self._steps, width).sum(axis=0), 1e3 * (now - tile))
                self.rows_left = y0
                self._tile_rows = self._next_tile_rows(width, height)
                if now - start + self._overhead + self._next_tile_seconds(height, now - tile) > self.budget:
                    break   # the next tile would likely end the redraw past the budget
            self.state = "refining" if self.rows_left else "complete"
        else:
            self.state = "cached"
        split["passes"] = time.perf_counter() - passes
        shown = time.perf_counter()
        with target.bind():
            self._show()
        split["show"] = time.perf_counter() - shown
        if self.state in ("refining", "complete"):   # what a refining redraw costs besides its tiles
            self._overhead = split["depth"] + split["scene"] + split["show"]
        for volume in found:
            volumes.update_record(volume.original, where="viewport", refining=self.tiles_left)
        return {"state": self.state, "ms": 1e3 * (time.perf_counter() - clock), "tiles_left": self.tiles_left,
                "split_ms": {k: 1e3 * v for k, v in split.items()}}

    def free_textures(self):
        """Let the shown pieces' GPU textures go now, while a GPU context is current (the next redraw uploads
        them again)."""
        self._preview_texture, self._tiles, self._tiles_drawn = None, None, 0

    def _new_image(self):
        """A new preview: its texture is made at the next show; the tiles' texture stays, to be cleared when
        the first tile comes (making one anew took 20 ms at 1920x1080, clearing it 5-12)."""
        self._preview_texture, self._tiles_drawn = None, 0

    def _uploading(self, view, found, tfs) -> bool:
        """Whether this redraw uploaded part of a volume's ray tables (`GPUPass.upload_step`): then it draws no
        pass, so that the uploads (110 MB for the 616k mesh) and a pass never block one redraw together."""
        for volume, tf in zip(found, tfs):
            settings = volume.original.bivar
            if tf is not None and volume.drawer().upload_step(tf, view, method=settings.method, mode=settings.mode,
                                                              model=volume.matrix, n_parts=settings.segments,
                                                              row_report=True):
                return True
        return False

    def _next_tile_seconds(self, height: int, last: float) -> float:
        """What the next tile should take: its rows' predicted time, else as long as the last one."""
        if self._rows is None or not self.rows_left:
            return last
        top = height - self.rows_left
        return 1e-3 * (self._costs.fixed + float(self._costs.ms(self._rows[top:top + self._tile_rows]).sum()))

    def _next_tile_rows(self, width: int, height: int) -> int:
        """Rows of the next tile (from the top of what is left): `TILE_PIXELS`' off the ray path, else those
        predicted (`_TileCosts` over the preview's rows) to draw in the budget's `TILE_SHARE`."""
        import numpy as np

        fixed = max(1, min(height, self.TILE_PIXELS // max(width, 1)))
        if self.TILE_SHARE is None or self._rows is None or not self.rows_left:
            return fixed
        top = height - self.rows_left
        spent = self._costs.fixed + np.cumsum(self._costs.ms(self._rows[top:]))
        # Rows that end before the share (a fit may price a visit at 0, so empty rows can cost 0 ms: with a
        # budget of 0 that still gives one row, not every empty row above the volume).
        share = self.TILE_SHARE * max(self.budget - self._overhead, 0.5 * self.budget)
        rows = int(np.searchsorted(spent, 1e3 * share, side="left"))
        if len(self._costs.samples) < 2:   # the preview alone cannot tell a visit's cost from a segment's
            rows = min(rows, fixed)
        rows = min(rows, max(1, self.TILE_MAX_PIXELS // max(width, 1)))
        step = self.TILE_ROW_STEP
        return max(1, min(self.rows_left, rows // step * step if rows >= step else rows))

    @property
    def tiles_left(self) -> int:
        """Tiles of the exact image still to draw, at the next tile's size."""
        return -(-self.rows_left // max(self._tile_rows, 1))

    def _show(self):
        """Draw the preview on the rows no tile covers yet, and the tiles, which each redraw that brings one
        draws into one region-sized texture (`_tiles`) as it comes: a redraw uploads and draws only its
        new tile (a few rows, not the region's 15 MB at 1280x720), and then draws two textures whatever
        the tiles so far. Drawing every tile on every redraw took llvmpipe 25 ms for 62 tiles at 1280x720;
        making them one image with numpy and uploading it, the first redraw of a complete image took
        60-250 ms at 1280x720 and 1920x1080."""
        import gpu

        from .gpu_pass import composite_texture
        from .gpu_rays import non_power_of_two, padded_texture
        width, height = self.size or (0, 0)
        if not self.pieces or not width or not height:
            return
        if self._preview_texture is None:   # the preview, as it is
            self._preview_texture = padded_texture(self.pieces[0][0][::-1], "RGBA32F")
        tiles = self.pieces[1:]
        if len(tiles) > self._tiles_drawn:
            size = (non_power_of_two(width), non_power_of_two(height))
            if self._tiles is None or (self._tiles.width, self._tiles.height) != size:
                self._tiles, self._tiles_drawn = gpu.types.GPUTexture(size, format="RGBA32F"), 0
            if self._tiles_drawn == 0:
                self._tiles.clear(format="FLOAT", value=(0.0, 0.0, 0.0, 0.0))
            # A frame buffer per redraw: GL shares textures between contexts, not frame buffers.
            with gpu.types.GPUFrameBuffer(color_slots=(self._tiles,)).bind():
                for image, _, y0 in tiles[self._tiles_drawn:]:   # disjoint rows over zeros: blending copies them
                    gpu.state.viewport_set(0, y0, width, image.shape[0])
                    composite_texture(padded_texture(image[::-1], "RGBA32F"), 1, y0)
            self._tiles_drawn = len(tiles)
        preview, factor, _ = self.pieces[0]
        shown = self.rows_left if tiles else min(preview.shape[0] * factor, height)
        if shown > 0:
            gpu.state.viewport_set(0, 0, width, shown)   # also undoes the offscreen passes' viewport
            composite_texture(self._preview_texture, factor, 0)
        if tiles and shown < height:
            gpu.state.viewport_set(0, shown, width, height - shown)
            composite_texture(self._tiles, 1, 0)

    @property
    def image(self):
        """(height, width, 4) numpy, top row first: what `_show` draws (the preview enlarged, the tiles over it)."""
        if not self.pieces:
            return None
        width, height = self.size
        preview, factor, _ = self.pieces[0]
        out = upsampled(preview, factor, width, height)
        for tile, _, y0 in self.pieces[1:]:
            out[height - y0 - tile.shape[0]:height - y0] = tile
        return out


def upsampled(image, factor: int, width: int, height: int):
    """The (height, width) image (top row first) that shows `image`, a preview `factor` times smaller, as
    `_show` draws it: each pixel factor x factor, the preview's rows aligned at the bottom (the region's)."""
    import numpy as np

    big = np.repeat(np.repeat(image[::-1], factor, axis=0), factor, axis=1)[:height, :width]
    return np.ascontiguousarray(big[::-1])


class _TileCosts:
    """A ray pass's ms = fixed + a x (visits + RAY_WEIGHT x rays) + b x segments, fitted to the view's passes.

    `fixed` is what a pass costs whatever its pixels (its dispatches, the entry layers' set-up).

    A visit to a culled cell costs a few plane tests; an integrated segment the transfer function's work,
    which differs by widget and mode (the Blunt Fin's rows through the fin cost 5-10x those above it per
    covered pixel). The three are fitted to the last `KEEP` passes (the preview and its tiles, each by its
    own counts), least squares in relative error, all >= 0; from fewer than three passes, or passes that
    cannot tell them apart, nothing is fixed and a segment costs `SEGMENT_WEIGHT` visits.
    """

    KEEP = 8
    #: What a ray costs besides its visits (its setup, the entry lookup, its pixel read back), in visits.
    RAY_WEIGHT = 2.0
    #: A segment in visits where the passes cannot tell.
    SEGMENT_WEIGHT = 4.0

    def __init__(self):
        self.samples = []   # ((visits with the rays' weight, segments), ms)
        self._rates = None

    @classmethod
    def features(cls, rows, width: int):
        """(r, 2) (visits + RAY_WEIGHT x width, segments) of (r, 2) rows of visits and segments `width` rays wide."""
        out = rows.astype(float)
        out[:, 0] += cls.RAY_WEIGHT * width
        return out

    def add(self, counts, ms: float):
        self.samples = (self.samples + [((float(counts[0]), float(counts[1])), float(ms))])[-self.KEEP:]
        self._rates = None

    def rates(self) -> tuple:
        """(fixed ms, ms per visit, ms per segment)."""
        import numpy as np

        from ..plan.cost import nonnegative_lstsq

        if self._rates is None:
            x = np.array([(1.0,) + c for c, _ in self.samples], float)
            t = np.array([ms for _, ms in self.samples], float)
            rates = None
            if len(t) >= 3 and np.linalg.matrix_rank(x / np.maximum(x.max(axis=0), 1e-9), tol=1e-2) == 3:
                rates = nonnegative_lstsq(x / t[:, None], np.ones(len(t)))
                rates = rates if rates[1:].sum() > 0 else None
            if rates is None:
                visit = t.sum() / max(float((x[:, 1] + self.SEGMENT_WEIGHT * x[:, 2]).sum()), 1.0)
                rates = np.array([0.0, visit, self.SEGMENT_WEIGHT * visit])
            self._rates = tuple(float(r) for r in rates)
        return self._rates

    @property
    def fixed(self) -> float:
        return self.rates()[0]

    def ms(self, rows):
        """Predicted ms of each of (r, 2) rows of features, beyond the pass's `fixed` ms."""
        _, a, b = self.rates()
        return a * rows[:, 0] + b * rows[:, 1]


class _PassTimes:
    """A view's last ray passes, (pixels, ms), and the line ms = fixed + per_pixel * pixels fitted to them."""

    KEEP = 8

    def __init__(self):
        self.samples = []

    def add(self, pixels: int, ms: float):
        self.samples = (self.samples + [(float(pixels), float(ms))])[-self.KEEP:]

    @property
    def known(self) -> bool:
        return bool(self.samples)

    def line(self) -> tuple:
        """(fixed ms, ms per pixel): least squares over the samples, both >= 0; one size only: all per pixel."""
        import numpy as np

        p, t = np.array(self.samples).T
        if np.ptp(p) > 0.1 * p.max():
            slope, fixed = np.polyfit(p, t, 1)
            if slope > 0 and fixed >= 0:
                return float(fixed), float(slope)
        return 0.0, float(t.sum() / max(p.sum(), 1.0))

    def pixels_in(self, ms: float) -> float:
        fixed, per_pixel = self.line()
        return max(ms - fixed, 0.0) / max(per_pixel, 1e-9)


_views: dict = {}   # RegionView3D pointer -> ProgressiveView
_MAX_VIEWS = 8


def _draw_callback():
    context = bpy.context
    space, region, rv3d = context.space_data, context.region, context.region_data
    if space is None or rv3d is None or space.shading.type == "WIREFRAME":
        return
    drawer = _views.get(rv3d.as_pointer())
    if drawer is None:
        while len(_views) >= _MAX_VIEWS:   # views closed since: their images go
            _views.pop(next(iter(_views)))
        drawer = _views[rv3d.as_pointer()] = ProgressiveView()
    from . import handlers
    shading = space.shading
    scene_key = (handlers.scene_generation, shading.type, getattr(shading, "show_xray", False),
                 space.overlay.show_overlays)
    try:
        result = drawer.redraw(context.evaluated_depsgraph_get(), rv3d.view_matrix, rv3d.window_matrix,
                               region.width, region.height, depth=True, scene_key=scene_key)
        if result["state"] in ("preparing", "preview", "refining"):
            bpy.app.timers.register(_redraw_views, first_interval=0.0)
    except Exception as error:
        key = ("view", str(error))
        if key not in _errors_shown:
            _errors_shown.add(key)
            print(f"bivar: viewport drawing failed: {error}")


def _redraw_views():
    _on_change("refine", None)
    return None


def _on_change(kind, id_data):
    wm = getattr(bpy.context, "window_manager", None)
    if wm is None:
        return
    for window in wm.windows:
        for area in window.screen.areas:
            if area.type == "VIEW_3D":
                area.tag_redraw()


def register():
    global _handle
    from . import handlers
    if _handle is None:
        _handle = bpy.types.SpaceView3D.draw_handler_add(_draw_callback, (), "WINDOW", "POST_VIEW")
    if _on_change not in handlers.listeners:
        handlers.listeners.append(_on_change)


def unregister():
    global _handle
    from . import handlers
    if _handle is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_handle, "WINDOW")
        _handle = None
    _views.clear()
    while _on_change in handlers.listeners:
        handlers.listeners.remove(_on_change)
    _errors_shown.clear()


def is_registered() -> bool:
    return _handle is not None
