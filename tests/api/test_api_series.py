"""The time series through the Python API (issue 17): bivar.read_series, and bivar.read of one step, of pieces and
of multi-block blocks."""
from __future__ import annotations

import numpy as np
import pytest

import bivar
import series_samples as ss
from bivar.core.errors import BivarError
from bivar.io.write_vtu import write_vtu


def test_read_series_and_one_step(tmp_path):
    pvd = ss.write_pvd(tmp_path)
    series = bivar.read_series(pvd)
    assert series.times == list(ss.TIMES)
    np.testing.assert_allclose(series.ranges.s, (ss.s_range(0)[0], ss.s_range(1.25)[1]), rtol=1e-12)
    by_step, by_time = bivar.read(pvd, step=1), bivar.read(tmp_path / "flow_%04d.vtu", time=0.6)
    single = bivar.read(tmp_path / "flow_0001.vtu")
    for mesh in (by_step, by_time):
        np.testing.assert_array_equal(mesh.scalar, single.scalar)
    with pytest.raises(BivarError, match=r"a time series of 3 steps"):
        bivar.read(pvd)
    with pytest.raises(BivarError, match="step and time both pick the step"):
        bivar.read(pvd, step=0, time=0.0)
    with pytest.raises(BivarError, match=r"step 3 is not a step of this series \(0 to 2\)"):
        bivar.read(pvd, step=3)
    with pytest.raises(BivarError, match="give a file's path or a pattern"):
        bivar.read_series(42)


def test_read_pieces_and_blocks(tmp_path):
    parts = ss.write_pvtu(tmp_path, 0.0, n_pieces=2)
    pieces = sorted((tmp_path / "parts").iterdir())
    (tmp_path / "m.vtm").write_text(ss.vtm_text([("left", [("a", f"parts/{pieces[0].name}")]),
                                                 ("right", [("b", f"parts/{pieces[1].name}")])]))
    write_vtu(ss.tet_grid(0.0), tmp_path / "one.vtu")
    assert bivar.read(parts).n_tets == bivar.read(tmp_path / "one.vtu").n_tets
    assert bivar.read(tmp_path / "m.vtm", blocks=["left"]).n_tets < bivar.read(tmp_path / "m.vtm").n_tets
