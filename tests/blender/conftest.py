"""The built extension zip, once per test run, and the Blenders to test it on (harness.py)."""
import sys

import pytest

from harness import selected_blenders
from support import ROOT

sys.path.insert(0, str(ROOT / "scripts"))
import build_extension  # noqa: E402


@pytest.fixture(scope="session")
def built(tmp_path_factory):
    out = tmp_path_factory.mktemp("ext")
    assert build_extension.main(["--out", str(out)]) == 0
    return out / f"bivar-{build_extension.package_version()}.zip"


@pytest.fixture(scope="session", params=selected_blenders(), ids=lambda label: f"blender{label}")
def blender(request):
    """A Blender version label of pyproject.toml's matrix: tests using it run once per Blender."""
    return request.param
