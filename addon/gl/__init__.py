"""The moderngl backend of the projected-tetrahedra pass (EGL, headless).

    >>> from bivar.gl import render_gl                          # doctest: +SKIP
    >>> image = render_gl(mesh, tf, camera, mode="analytic")     # doctest: +SKIP

Importing this package is cheap; moderngl is imported when a context is made.
"""
from .renderer import GLRenderer, GLStats, render_gl  # noqa: F401
from .context import GLUnavailableError, egl_available  # noqa: F401
