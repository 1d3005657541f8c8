"""A headless moderngl context on EGL, polite to any context already current.

``moderngl.create_standalone_context(backend="egl")`` makes its new context
current and leaves it so; inside Blender (whose ``gpu`` module draws through
its own EGL context on the same thread) that would make Blender's later draws
silently return zeros. So the EGL display/surfaces/context current before we
create ours are saved with ``eglGetCurrent*`` and restored right after, and
every later use goes through ``with ctx:`` (glcontext's EGL backend saves and
restores the current context around the block itself).
"""
from __future__ import annotations

import ctypes
import ctypes.util
import threading

from ..core.errors import BivarError

_EGL_DRAW = 0x3059
_EGL_READ = 0x305A


class GLUnavailableError(BivarError):
    """No usable OpenGL 3.3 context through EGL."""


class GLRenderError(BivarError):
    """Input the GL pass cannot render (limits of the context, unsupported settings)."""


class RayPathRefused(GLRenderError):
    """A view the ray path cannot draw exactly but projected tetrahedra can (overlapping cells):
    ``method="auto"`` draws it with PT instead and says so in the stats."""


_HINT = ("the gl backend renders headless through EGL: install Mesa's EGL and GL drivers "
         "(Debian/Ubuntu: apt-get install libegl1 libegl-mesa0 libgl1 libgl1-mesa-dri), or use --backend cpu")


def _libegl():
    name = ctypes.util.find_library("EGL") or "libEGL.so.1"
    try:
        lib = ctypes.CDLL(name)
    except OSError:
        return None
    for fn in ("eglGetCurrentDisplay", "eglGetCurrentContext", "eglGetCurrentSurface"):
        getattr(lib, fn).restype = ctypes.c_void_p
    lib.eglGetCurrentSurface.argtypes = [ctypes.c_int]
    lib.eglMakeCurrent.argtypes = [ctypes.c_void_p] * 4
    lib.eglMakeCurrent.restype = ctypes.c_uint
    return lib


def egl_available() -> bool:
    """True when libEGL can be loaded (a context may still fail to start)."""
    return _libegl() is not None


class _SavedEGL:
    """The calling thread's current EGL context, to put back later."""

    def __init__(self):
        self.lib = _libegl()
        self.state = None
        if self.lib is not None:
            ctx = self.lib.eglGetCurrentContext()
            if ctx:
                self.state = (self.lib.eglGetCurrentDisplay(), self.lib.eglGetCurrentSurface(_EGL_DRAW),
                              self.lib.eglGetCurrentSurface(_EGL_READ), ctx)

    def restore(self):
        if self.lib is None:
            return
        if self.state is not None:
            self.lib.eglMakeCurrent(*self.state)
        else:
            display = self.lib.eglGetCurrentDisplay()
            if display:
                self.lib.eglMakeCurrent(display, None, None, None)  # nothing was current before


class Active:
    """Re-entrant ``with`` for a moderngl context.

    glcontext's EGL ``__exit__`` restores the context that was current at the
    matching ``__enter__``, but a nested enter/exit pair leaves *no* context
    current afterwards; so only the outermost level enters and exits.
    """

    def __init__(self, ctx):
        self.ctx = ctx
        self.depth = 0

    def __enter__(self):
        if self.depth == 0:
            self.ctx.__enter__()
        self.depth += 1
        return self.ctx

    def __exit__(self, *exc):
        self.depth -= 1
        if self.depth == 0:
            self.ctx.__exit__(*exc)


_SHARED = {}
_LOCK = threading.Lock()


def create_context():
    """A new standalone moderngl context (OpenGL >= 3.3) on EGL.

    Raises
    ------
    GLUnavailableError
        When moderngl, libEGL or a GL driver is missing, with what to install.
    """
    try:
        import moderngl
    except ImportError as error:
        from ..extras import install_hint

        raise GLUnavailableError(f"moderngl is not installed ({error}); {install_hint('moderngl')}, "
                                 "or use --backend cpu") from None
    if not egl_available():
        raise GLUnavailableError(f"libEGL not found: {_HINT}")
    saved = _SavedEGL()
    try:
        ctx = moderngl.create_standalone_context(backend="egl", require=330)
    except Exception as error:  # moderngl raises plain Exceptions here
        raise GLUnavailableError(f"cannot create an OpenGL 3.3 context on EGL ({error}): {_HINT}") from None
    finally:
        saved.restore()
    return ctx


def shared_context():
    """One context per process, made on first use."""
    with _LOCK:
        ctx = _SHARED.get("ctx")
        if ctx is None:
            ctx = _SHARED["ctx"] = create_context()
        return ctx
