"""Fixtures the tests share. tests/ mirrors the package (core/, io/, plan/, gl/, cli/, blender/);
plain helpers (sample paths, `grid_mesh`, `make_tf`) are in support.py. This folder is on
sys.path once pytest has loaded this file, so `from support import ...` works everywhere."""
import pytest


@pytest.fixture(scope="session")
def gl():
    """The moderngl backend on Mesa's EGL. No skip: .ci/run installs Mesa's EGL, so a missing
    context is a failure."""
    from bivar.gl.context import shared_context

    shared_context()
    import bivar.gl

    return bivar.gl
