#!/usr/bin/env bash
# The numerical tests once more on the other side of the two things that change floating-point
# results between machines: numpy 2 (.venv-py3.13, made by scripts/setup.sh) instead of .venv's
# numpy 1.26, and numpy's AVX-512 kernels switched off (NPY_DISABLE_CPU_FEATURES), so that a
# machine with AVX-512 also checks one without. On a CPU without AVX-512 the switch changes
# nothing. docs/reproducibility.md says what is promised across machines.
#
#   bash scripts/check_numerics.sh [pytest arguments]     # after scripts/setup.sh; CI runs it
set -euo pipefail
cd "$(dirname "$0")/.."
python=.venv-py3.13/bin/python
[ -x "$python" ] || { echo "check_numerics: $python is missing: run bash scripts/setup.sh" >&2; exit 1; }
off=$("$python" -c "from bivar.doctor import avx512_off; print(avx512_off())")
echo "check_numerics: $("$python" --version), numpy $("$python" -c 'import numpy; print(numpy.__version__)'), NPY_DISABLE_CPU_FEATURES=\"$off\""
# On every core (pytest-xdist). Not again here, as nothing in them is a floating-point result of numpy's:
# the tests that time themselves (marker `timing`; 60 s) and `bivar doctor`'s (it reports on bpy, which
# this venv leaves out).
NPY_DISABLE_CPU_FEATURES="$off" "$python" -m pytest -q -p no:cacheprovider -n auto --dist loadfile -m "not timing" \
    tests/core tests/plan tests/gl tests/cli --ignore=tests/cli/test_doctor.py "$@"
