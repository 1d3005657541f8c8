#!/usr/bin/env bash
# The ray-casting issue's GPU table in one call of the device tool: both GL paths, analytic and 1d, on the
# Blunt Fin at 512x512 (with errors) and 1920x1080, and the 4M-tet stand-in at 1920x1080 (the goals: 500
# frames per second analytic on the Blunt Fin at 1920x1080, 30 on 4M tets). The device machine has Python
# and numpy but no moderngl, no EGL loader and no network, so what it needs travels in .gpu/ (git ignores it):
#
#   bash benchmarks/gpu_table.sh fetch     # here, once: moderngl's wheels for the device's Python 3.12, the
#                                          # EGL loader's .debs, the Blunt Fin's CPU references (512x512)
#   device tool: run  command "bash benchmarks/gpu_table.sh"  carry [".gpu"]  timeout_s 540
#
# Writes $OUT/gpu_table.md (bench_gl.py's tables, the GL renderer first) and $OUT/gpu_table.log. VTK's
# wheel is over what may travel, so there is no VTK column: set the times beside the llvmpipe table's
# VTK frames in docs/speed_vs_error.md. The 1920x1080 rows have no error (a CPU reference of that size
# takes many minutes); the 512x512 rows give the GPU's error for the same shaders.
set -euo pipefail
cd "$(dirname "$0")/.."
GPU=.gpu
if [ "${1:-}" = fetch ]; then
    mkdir -p "$GPU/whl" "$GPU/deb" "$GPU/refs" /tmp/gpu_table_apt/partial
    # moderngl and glcontext only: numpy and matplotlib are in the device's image (device/KINDS.md).
    .venv/bin/python -m pip download --quiet --no-deps --only-binary=:all: --python-version 3.12 \
        --implementation cp --platform manylinux_2_17_x86_64 --platform manylinux2014_x86_64 -d "$GPU/whl" \
        "moderngl==$(.venv/bin/python -c 'import moderngl; print(moderngl.__version__)')" \
        "glcontext==$(.venv/bin/python -c 'import importlib.metadata as m; print(m.version("glcontext"))')"
    apt=(-oAPT::Architecture=amd64 -oAPT::Architectures=amd64 -oDir::State::Lists=/tmp/gpu_table_apt)
    apt-get "${apt[@]}" update -qq
    (cd "$GPU/deb" && apt-get "${apt[@]}" download libegl1 libglvnd0 libopengl0 libgl1 libglx0 libgles2)
    cp out/bench_gl/ref_bluntfin_512x512_{analytic,1d}.{npy,json} "$GPU/refs/" 2>/dev/null ||
        echo "gpu_table: no CPU references in out/bench_gl: run benchmarks/bench_gl.py --samples bluntfin first," \
             "or the 512x512 rows go without errors" >&2
    du -sh "$GPU"
    exit 0
fi

# On the device machine.
[ -d "$GPU/whl" ] || { echo "gpu_table: $GPU/whl is missing: run 'bash benchmarks/gpu_table.sh fetch' here first" >&2; exit 1; }
OUT=${OUT:-out/gpu_table}
mkdir -p "$OUT"
for f in "$GPU"/deb/*.deb; do dpkg -x "$f" /; done
ldconfig
vendor=/usr/local/nvidia/share/glvnd/egl_vendor.d/10_nvidia.json
[ -e "$vendor" ] && export __EGL_VENDOR_LIBRARY_FILENAMES=$vendor
python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/site "$GPU"/whl/*.whl
ln -sfn "$PWD/addon" /tmp/site/bivar     # the package's source is addon/ (pyproject.toml's package-dir)
export PYTHONPATH=/tmp/site PYTHONUNBUFFERED=1
{
    nvidia-smi --query-gpu=name,driver_version --format=csv,noheader 2>/dev/null || true
    python3 -m bivar.cli doctor --no-blender    # the GL renderer, the CPU, the quick check render
    common=(--modes analytic 1d --methods pt rays auto --no-vtk --frames 10)
    refs=()
    [ -e "$GPU/refs/ref_bluntfin_512x512_analytic.npy" ] || refs=(--no-error)
    python3 benchmarks/bench_gl.py --samples bluntfin --sizes 512x512 "${common[@]}" "${refs[@]}" --out "$GPU/refs"
    mkdir -p "$OUT/512" && cp "$GPU/refs/results.json" "$OUT/512/"
    python3 benchmarks/bench_gl.py --samples bluntfin standin4m --sizes 1920x1080 "${common[@]}" --no-error \
        --out "$OUT/1080"
} 2>&1 | tee "$OUT/gpu_table.log"
grep -E '^\|' "$OUT/gpu_table.log" > "$OUT/gpu_table.md"
