"""bivar: bivariate transfer functions on tetrahedral meshes.

The same package is the command line's Python package (``import bivar``) and
the Blender extension (``bl_ext.<repository>.bivar``, built by
``scripts/build_extension.py``). Importing it loads nothing: Blender calls
`register` / `unregister`, which bring in the bpy layer (`bivar.blender`)
only then, so the command line and the numpy core never import bpy.

The bpy layer's property callbacks (``update=``, ``poll=``) live here, in
the package's top-level module, and `bivar.blender` refers to them: Blender
4.2 ends every process that enabled the extension with a segmentation fault
(at interpreter shutdown, after unregister) when a property callback is a
function of a module in a sub-package (``bivar.blender.props``); the same
functions defined here do not crash it. 4.5 and later do not crash either way.

The Python API (`bivar.read`, `bivar.render`, `bivar.TransferFunction`, ...,
docs/api.md) lives in `bivar.api`; its names are attributes of the package
that import `bivar.api` on first use (`__getattr__` below), so ``import
bivar`` itself still loads nothing.
"""

#: The package's one version: pyproject.toml reads it (dynamic version), so do
#: the Blender manifest (scripts/build_extension.py), ``bivar --version`` and the stats JSON.
__version__ = "0.1.0"

#: ``bl_idname`` of the transfer-function node tree (`bivar.blender.nodes.base.BivarTransferTree`).
TREE_IDNAME = "BivarTransferTree"

#: ``bl_idname`` of the render engine (`bivar.blender.engine.BivarRenderEngine`): here, below both the
#: engine and the compositing companion that name it, so neither imports the other for it.
ENGINE_ID = "BIVAR"


def register():
    """Blender entry point: register every class, menu and handler of the add-on."""
    from . import blender
    blender.register()


def unregister():
    """Blender entry point: undo `register` completely."""
    from . import blender
    blender.unregister()


def is_bivar_tree(_self, tree):
    """``poll=`` of ``Object.bivar.tree``: only bivar transfer-function trees (see the module note)."""
    return tree.bl_idname == TREE_IDNAME


def tree_property_changed(self, context=None):
    """`update=` callback of every node property: the node's tree changed (see the module note)."""
    from .blender import handlers
    handlers.tree_changed(self.id_data)


def object_settings_changed(self, context=None):
    """`update=` callback of ``Object.bivar``'s properties (see the module note)."""
    from .blender import handlers
    handlers.object_changed(self.id_data)


#: The names `bivar.api` exports, reachable as ``bivar.<name>`` (loaded on first use).
_API = ("BACKENDS", "MODES", "METHODS", "read", "read_series", "TransferFunction", "Box", "Gaussian",
        "TriangleBands", "SineBands", "Shading", "Transfer1D", "Camera", "starter_tf", "load_tf", "save_tf",
        "load_camera", "save_camera", "render", "Renderer", "Image", "histogram", "BandWarning")


def __getattr__(name):
    if name in _API:
        from . import api
        return getattr(api, name)
    raise AttributeError(f"module 'bivar' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_API))
