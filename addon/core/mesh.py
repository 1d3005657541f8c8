"""Tetrahedral meshes with a point scalar and its gradient (spec section 1)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class TetMesh:
    """A tetrahedral mesh ready to render.

    Attributes
    ----------
    points : (n, 3) float64
    tets : (m, 4) int64 point indices
    scalar : (n,) float64, the point scalar ``s``
    scalar_name : str
    gradient : (n, 3) float64, volume-weighted per-vertex gradient ``grad_v``
    gmag : (n,) float64, gradient magnitude ``g`` (``|grad_v|`` or a named array)
    degenerate : (m,) bool, cells with ``|V| <= 1e-12 L^3``; they are never rendered
    notes : list of str, what the import did (cells split, cell data averaged, ...)
    """

    points: np.ndarray
    tets: np.ndarray
    scalar: np.ndarray
    scalar_name: str
    gradient: np.ndarray
    gmag: np.ndarray
    degenerate: np.ndarray
    notes: list = field(default_factory=list)

    @property
    def n_points(self) -> int:
        return len(self.points)

    @property
    def n_tets(self) -> int:
        return len(self.tets)
