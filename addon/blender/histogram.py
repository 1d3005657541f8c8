"""The (s, g) histogram of a volume object's data with every widget's footprint, as an Image.

Counts come from `bivar.core.analysis.histogram2d` (cached per mesh and
window); the picture is drawn with numpy: log(1 + count) (or the count) in
grey over the window the object's settings choose (zoom: ``histogram_s_range``,
``histogram_g_min``, ``histogram_g_max``), each widget's support box in its
colour, Gaussian 1-sigma ellipses, band peaks as vertical lines, the
opacity's shape of trapezoids, tents and ramps. It is written into the
Image ``obj.bivar.histogram`` (open it in an Image Editor) and into a preview icon that the node editor's bivar
panel shows. It listens to `handlers.listeners` as the viewport does: a
tree change redraws the pictures of the objects that use the tree, an
object change that object's; only the overlay is redrawn when a widget changes.
"""
import bpy
import numpy as np

WIDTH, HEIGHT = 512, 256  # s along x, g along y (row 0 at the bottom, as Blender stores images)
_counts = {}  # (mesh session_uid, revision, view) -> (base rgba, s_edges, g_edges)
_previews = None


def axis_ranges(mesh, s_range=(0.0, 0.0), g_min: float = 0.0, g_max: float = 0.0):
    """The (s, g) window a histogram shows: ``s_range`` with equal ends (the default) is the data's
    whole s range; g runs from ``g_min`` to ``g_max``, or to the data's largest g where ``g_max`` is
    not above ``g_min`` (the default). Raises ValueError, naming it, for an empty window."""
    s_lo, s_hi = map(float, s_range)
    if s_lo > s_hi:
        raise ValueError(f"histogram s range: lo {s_lo:g} > hi {s_hi:g}")
    if s_lo == s_hi:
        s_lo, s_hi = float(mesh.scalar.min()), float(mesh.scalar.max())
    g_lo, g_hi = float(g_min), float(g_max)
    if not g_hi > g_lo:
        g_hi = float(mesh.gmag.max()) or 1.0
        if not g_hi > g_lo:
            raise ValueError(f"histogram g min {g_lo:g} is not below the data's largest g, {g_hi:g}")
    return (s_lo, s_hi), (g_lo, g_hi)


def base_picture(mesh, s_range=(0.0, 0.0), g_min: float = 0.0, g_max: float = 0.0, log: bool = True):
    """The bare histogram of the (s, g) window (`axis_ranges`): (HEIGHT, WIDTH, 4) float32 (row 0 at
    the bottom), s edges, g edges. Grey is log(1 + count) (``log``) or the count, over the window's
    largest, so a zoomed window uses the whole grey scale for the counts inside it."""
    from ..core.analysis import histogram2d
    s_range, g_range = axis_ranges(mesh, s_range, g_min, g_max)
    counts, s_edges, g_edges = histogram2d(mesh, bins=(WIDTH // 2, HEIGHT // 2), s_range=s_range,
                                           g_range=g_range)
    level = counts.T.astype(np.float64)  # (g, s)
    if log:
        level = np.log1p(level)
    level /= max(level.max(), 1e-30)
    grey = np.repeat(np.repeat(level, 2, axis=0), 2, axis=1).astype(np.float32)
    rgba = np.dstack([0.03 + 0.9 * grey, 0.03 + 0.9 * grey, 0.05 + 0.9 * grey, np.ones_like(grey)])
    return rgba, s_edges, g_edges


def draw(mesh, tf, s_range=(0.0, 0.0), g_min: float = 0.0, g_max: float = 0.0, log: bool = True) -> np.ndarray:
    """The histogram picture with the footprints of `tf` (no bpy needed)."""
    return overlay(*base_picture(mesh, s_range, g_min, g_max, log), tf)


def view_of(obj) -> tuple:
    """The object's histogram window and scale: (s_range, g_min, g_max, log), `base_picture`'s arguments."""
    settings = obj.bivar
    return (tuple(settings.histogram_s_range), settings.histogram_g_min, settings.histogram_g_max,
            settings.histogram_log)


def _base(obj, mesh):
    view = view_of(obj)
    key = (obj.data.session_uid, obj.data.bivar_tets.revision, view)
    hit = _counts.get(key)
    if hit is None:
        hit = base_picture(mesh, *view)
        for stale in [k for k in _counts if k[0] == key[0]]:
            del _counts[stale]
        _counts[key] = hit
    return hit


def overlay(base, s_edges, g_edges, tf) -> np.ndarray:
    """`base` with the footprints of the widgets of `tf` drawn on it (a new array)."""
    img = base.copy()
    h, w = img.shape[:2]
    s0, s1, g0, g1 = s_edges[0], s_edges[-1], g_edges[0], g_edges[-1]

    def px(s):
        return (np.asarray(s, float) - s0) / (s1 - s0) * w

    def py(g):
        return (np.asarray(g, float) - g0) / (g1 - g0) * h

    def plot(x, y, color):
        x, y = np.asarray(x, float), np.asarray(y, float)
        ok = np.isfinite(x) & np.isfinite(y)
        xi, yi = np.floor(x[ok]).astype(int), np.floor(y[ok]).astype(int)
        for dx in (0, 1):  # two pixels wide
            sel = (xi + dx >= 0) & (xi + dx < w) & (yi >= 0) & (yi < h)
            img[yi[sel], xi[sel] + dx, :3] = color

    def segment(xa, ya, xb, yb, color):
        n = int(max(abs(xb - xa), abs(yb - ya), 1) * 2) + 1
        t = np.linspace(0.0, 1.0, min(n, 8 * (w + h)))
        plot(np.clip(xa + (xb - xa) * t, -1, w + 1), np.clip(ya + (yb - ya) * t, -1, h + 1), color)

    for index, widget in enumerate(tf.widgets):
        fp = widget.footprint(index, s0, s1)
        color = np.clip(np.asarray(fp["color"], np.float32), 0.0, 1.0)
        color = 0.25 + 0.75 * color  # keep dark colours visible on the dark histogram
        bs0, bs1, bg0, bg1 = fp["box"]
        xa, xb, ya, yb = px(bs0), px(bs1), py(bg0), py(bg1)
        for a, b, c, d in ((xa, ya, xb, ya), (xb, ya, xb, yb), (xb, yb, xa, yb), (xa, yb, xa, ya)):
            segment(a, b, c, d, color)
        if "center" in fp:
            t = np.linspace(0.0, 2 * np.pi, 720)
            plot(px(fp["center"][0] + fp["sigma"][0] * np.cos(t)),
                 py(fp["center"][1] + fp["sigma"][1] * np.sin(t)), color)
        profile = [(px(s), py(g)) for s, g in fp.get("profile", ())]
        for (a, b), (c, d) in zip(profile[:-1], profile[1:]):
            segment(a, b, c, d, 0.6 * color)
        for peak in fp.get("peaks", [])[:WIDTH]:
            x = px(peak)
            ys = np.arange(max(0.0, min(ya, yb)), min(h, max(ya, yb)), 3.0)  # dotted
            plot(np.full_like(ys, x), ys, color)
    return img


def _previews_collection():
    global _previews
    if _previews is None:
        import bpy.utils.previews
        _previews = bpy.utils.previews.new()
    return _previews


def preview(obj):
    """The preview icon of the object's histogram, or None before the first update."""
    if _previews is None:
        return None
    return _previews.get(obj.name_full)


def update(obj) -> str | None:
    """Redraw the histogram image of a volume object; return an error text, or None."""
    from . import handlers, storage
    if obj is None or not obj.bivar.is_volume:
        return None
    try:
        mesh = storage.load_object(obj)
    except ValueError as exc:
        return str(exc)
    if mesh is None:
        return "the object holds no tetrahedral data"
    try:
        base, s_edges, g_edges = _base(obj, mesh)
    except ValueError as exc:   # an empty window: say so, keep the last picture
        return str(exc)
    error = None
    if obj.bivar.tree is not None:
        try:
            pixels = overlay(base, s_edges, g_edges, handlers.transfer_function(obj.bivar.tree))
        except Exception as exc:  # an invalid widget: show the bare histogram, say why
            pixels, error = base, str(exc)
    else:
        pixels = base
    image = obj.bivar.histogram
    if image is None or tuple(image.size) != (WIDTH, HEIGHT):
        image = bpy.data.images.new(f"bivar histogram {obj.name}", WIDTH, HEIGHT, alpha=True,
                                    float_buffer=True)
        image.colorspace_settings.name = "Non-Color"
        obj.bivar.histogram = image
    image.pixels.foreach_set(pixels.ravel())
    image.update()
    icon = _previews_collection().get(obj.name_full) or _previews_collection().new(obj.name_full)
    icon.image_size = (WIDTH, HEIGHT)
    icon.image_pixels_float.foreach_set(pixels.ravel())
    for window in getattr(bpy.context.window_manager, "windows", []):
        for area in window.screen.areas:
            if area.type in ("NODE_EDITOR", "IMAGE_EDITOR", "PROPERTIES"):
                area.tag_redraw()
    return error


def _on_change(kind, id_data):
    from .handlers import users_of
    if kind == "tree":
        objects = users_of(id_data)
    elif kind == "object":
        objects = [id_data]
    else:
        return
    for obj in objects:
        try:
            update(obj)
        except (RuntimeError, AttributeError):
            # Blender also calls tree updates where ID data may not be written (file reading,
            # drawing); the image is redrawn at the next edit or with Refresh Histogram.
            pass


def register():
    from . import handlers
    if _on_change not in handlers.listeners:
        handlers.listeners.append(_on_change)


def unregister():
    global _previews
    from . import handlers
    while _on_change in handlers.listeners:
        handlers.listeners.remove(_on_change)
    if _previews is not None:
        import bpy.utils.previews
        bpy.utils.previews.remove(_previews)
        _previews = None
    _counts.clear()
