#!/usr/bin/env bash
# Create .venv at the repository root with bivar and its test tools installed (bpy 5.0.1
# included), then one venv per other Blender the extension is tested on, as listed in
# pyproject.toml's [tool.bivar.blenders] (bpy 4.2 and 4.5 for Python 3.11, 5.2 and 5.3 for 3.13).
#
#   bash scripts/setup.sh                    # everything (what CI does)
#   BIVAR_BLENDERS=5.0 bash scripts/setup.sh # only .venv: see tests/blender/README.md
#
# Without BIVAR_BLENDERS it also makes .venv-py3.13: bivar on Python 3.13 with numpy 2 (no bpy),
# where scripts/check_numerics.sh (run by .ci/run) runs the numerical tests again.
set -euo pipefail
cd "$(dirname "$0")/.."
# pip's wheel cache would hold a second copy of every bpy wheel (about 350 MB each).
export PIP_NO_CACHE_DIR=1

# Disk: about 2 GB for .venv, 1.2 GB per other Blender's venv, 1 GB for .venv-py3.13 (measured
# sizes, with room for pip's unpacking). Refuse up front rather than fail half-installed.
need_mb=0 selected=${BIVAR_BLENDERS:-}
[ -x .venv/bin/python ] || need_mb=$((need_mb + 2000))
for venv in $(sed -n 's/^"[0-9.]*" = {.*venv = "\(\.venv-[^"]*\)".*/\1/p' pyproject.toml); do
    label=${venv#.venv-bpy-}
    case " ${selected//,/ } " in "  "|*" $label "*) [ -x "$venv/bin/python" ] || need_mb=$((need_mb + 1200)) ;; esac
done
[ -n "$selected" ] || [ -x .venv-py3.13/bin/python ] || need_mb=$((need_mb + 1000))
free_mb=$(df -Pm . | awk 'NR == 2 { print $4 }')
if [ "$need_mb" -gt "$free_mb" ]; then
    echo "setup: the venvs still to make need about $need_mb MB of disk; $(pwd) has $free_mb MB free (df -h .)" >&2
    exit 1
fi

# The Python X.Y interpreter: on PATH, else one pyenv installed (these machines carry 3.13 there).
find_python() {
    local want=$1 candidate
    for candidate in "python$want" \
        $(ls -d "$(pyenv root 2>/dev/null || echo "$HOME/.pyenv")"/versions/"$want"*/bin/python"$want" 2>/dev/null | sort -V -r); do
        if command -v "$candidate" >/dev/null 2>&1 &&
            "$candidate" -c "import sys; sys.exit(sys.version_info[:2] != tuple(map(int, '$want'.split('.'))))" 2>/dev/null; then
            command -v "$candidate"; return 0
        fi
    done
    return 1
}

# A venv that git ignores (Python 3.11's venv does not write its own .gitignore).
make_venv() {
    local python=$1 dir=$2
    [ -x "$dir/bin/python" ] || "$python" -m venv "$dir"
    [ -e "$dir/.gitignore" ] || echo '*' > "$dir/.gitignore"
    "$dir/bin/python" -m pip install --quiet --upgrade pip
}

python=$(find_python 3.11) || {
    echo "setup: needs Python 3.11 (bpy 5.0.1 is built for 3.11 only); none found on PATH or under pyenv" >&2
    exit 1
}
make_venv "$python" .venv
.venv/bin/python -m pip install --quiet -e '.[test]'
echo "setup: .venv ready ($(.venv/bin/python --version), bpy $(.venv/bin/python -c 'import importlib.metadata as m; print(m.version("bpy"))'))"

# label, Python, venv and requirements of every other Blender, from pyproject.toml.
entries=$(.venv/bin/python - <<'EOF'
import os, tomllib
selected = os.environ.get("BIVAR_BLENDERS", "").replace(",", " ").split()
with open("pyproject.toml", "rb") as handle:
    blenders = tomllib.load(handle)["tool"]["bivar"]["blenders"]
for label, entry in blenders.items():
    if entry["venv"] != ".venv" and (not selected or label in selected):
        print(label, entry["python"], entry["venv"], *entry["requires"])
EOF
)
while read -r label version venv requires; do
    [ -n "$label" ] || continue
    python=$(find_python "$version") || {
        echo "setup: Blender $label needs Python $version; none found on PATH or under pyenv" >&2
        exit 1
    }
    make_venv "$python" "$venv"
    # shellcheck disable=SC2086  # the requirements are separate words
    "$venv/bin/python" -m pip install --quiet $requires
    echo "setup: $venv ready (Blender $label: $($venv/bin/python --version), $requires)"
done <<< "$entries"

if [ -z "${BIVAR_BLENDERS:-}" ]; then
    python=$(find_python 3.13) || {
        echo "setup: the Python 3.13 test venv needs Python 3.13; none found on PATH or under pyenv" >&2
        exit 1
    }
    make_venv "$python" .venv-py3.13
    .venv-py3.13/bin/python -m pip install --quiet -e '.[test]' 'numpy>=2'
    echo "setup: .venv-py3.13 ready ($(.venv-py3.13/bin/python --version), numpy $(.venv-py3.13/bin/python -c 'import numpy; print(numpy.__version__)'))"
fi
