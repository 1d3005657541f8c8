"""The built extension zip, once per test run (tests/blender/harness.py runs the sessions)."""
import sys

import pytest

from support import ROOT

sys.path.insert(0, str(ROOT / "scripts"))
import build_extension  # noqa: E402


@pytest.fixture(scope="session")
def built(tmp_path_factory):
    out = tmp_path_factory.mktemp("ext")
    assert build_extension.main(["--out", str(out)]) == 0
    return out / "bivar-0.1.0.zip"
