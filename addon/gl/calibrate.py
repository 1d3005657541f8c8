"""The moderngl backend's cost model: `bivar.plan.calibrate` run with `GLRenderer`, kept per GL renderer.

`shared_model` gives this process's GL context its model: kept from an
earlier process on this machine (named by ``GL_RENDERER`` and ``GL_VERSION``),
else timed now (6-8 s on a quiet 2-core llvmpipe machine) and kept.
"""
from __future__ import annotations

from ..plan.calibrate import calibrate, keep_model, kept_model, model_path as _kept_path
from ..plan.cost import CostModel

_MODELS: dict = {}   # id(context) -> model


def fitted_on(ctx) -> tuple:
    """What a model of `ctx` is kept under (`bivar.plan.calibrate.model_path`)."""
    from .context import Active

    with Active(ctx):
        info = ctx.info
    return info.get("GL_RENDERER"), info.get("GL_VERSION")


def _context(context):
    from .context import shared_context

    return context if context is not None else shared_context()


def model_path(context=None):
    """Where the cost model of `context` (default: the shared one) is kept on this machine."""
    return _kept_path(fitted_on(_context(context)))


def shared_model(renderer_class, context=None, *, fit: bool = True) -> CostModel | None:
    """The cost model of this process's GL context: kept from an earlier process on this machine, else
    calibrated now with `renderer_class` (and kept); with ``fit=False`` None instead of calibrating
    (a one-shot render, which the ~10 s of timing would dominate)."""
    ctx = _context(context)
    if id(ctx) not in _MODELS:
        model = kept_model(fitted_on(ctx))
        if model is None and not fit:
            return None
        _MODELS[id(ctx)] = model if model is not None else fit_and_keep(renderer_class, ctx)
    return _MODELS[id(ctx)]


def fit_and_keep(renderer_class, context=None) -> CostModel:
    """Time the calibration's scenes now (`bivar.plan.calibrate.calibrate`, one `renderer_class` per mesh:
    `bivar.gl.GLRenderer`, given, not imported) and keep the model for later processes, replacing a kept
    one; this process's auto frames use it from here on."""
    from .context import Active

    ctx = _context(context)
    with Active(ctx):
        rays = ctx.version_code >= 430   # the ray path's compute shaders (`bivar.gl.raycast`)
    model = calibrate(lambda mesh: renderer_class(mesh, context=ctx), rays_available=rays)
    keep_model(fitted_on(ctx), model)
    _MODELS[id(ctx)] = model
    return model
