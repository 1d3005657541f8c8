"""bivar: bivariate transfer functions on tetrahedral meshes.

The same package is the command line's Python package (``import bivar``) and
the Blender extension (``bl_ext.<repository>.bivar``, built by
``scripts/build_extension.py``). Importing it loads nothing: Blender calls
`register` / `unregister`, which bring in the bpy layer (`bivar.blender`)
only then, so the command line and the numpy core never import bpy.
"""


def register():
    """Blender entry point: register every class, menu and handler of the add-on."""
    from . import blender
    blender.register()


def unregister():
    """Blender entry point: undo `register` completely."""
    from . import blender
    blender.unregister()
