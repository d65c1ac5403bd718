#!/usr/bin/env bash
# Eclat against Mitsuba 3.9.1 on the shared Cornell box, same machine, same cores.
#
# Creates (once) a Python venv outside the repository with mitsuba==3.9.1,
# builds Eclat (release), then runs both renderers alternately for several
# rounds and prints a table: time, samples/s, time ratio, relative MSE against
# Tungsten's reference, and equal-time error. Not for CI (it downloads
# Mitsuba and takes minutes).
#
# Usage: bench/compare-mitsuba.sh [--native] [--rounds N] [--spp N] [--threads N] [--resolution N] [--json FILE]
#   --native  build Eclat with -C target-cpu=native (into target/native) instead of the
#             portable x86-64 release build; Mitsuba's LLVM variant JIT-compiles for the
#             host CPU, so this is the like-for-like comparison. Images are identical.
# Needs: python3 with venv, network access for pip (first run), libLLVM >= 16 for
# Mitsuba's llvm_ad_rgb variant (found automatically, or set DRJIT_LIBLLVM_PATH).
# Environment: ECLAT_BENCH_VENV (default ${XDG_CACHE_HOME:-~/.cache}/eclat-bench/venv),
#              ECLAT_SCENES (default ../shared/scenes/cornell-box relative to the repo).
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${ECLAT_BENCH_VENV:-${XDG_CACHE_HOME:-$HOME/.cache}/eclat-bench/venv}"
scenes="${ECLAT_SCENES:-$repo/../shared/scenes/cornell-box}"

if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
if ! "$venv/bin/python" -c 'import mitsuba, sys; sys.exit(mitsuba.__version__ != "3.9.1")' 2>/dev/null; then
    "$venv/bin/pip" install --quiet "mitsuba==3.9.1"
fi

# Dr.Jit's LLVM backend (llvm_ad_rgb) needs libLLVM >= 16 (Debian 12 ships 14 and 15
# by default, which fail with "Cannot select ... fminimum"): `apt-get install libllvm19`.
if [ -z "${DRJIT_LIBLLVM_PATH:-}" ]; then
    for lib in $(ls -v /usr/lib/x86_64-linux-gnu/libLLVM-[0-9]*.so /usr/lib/llvm-*/lib/libLLVM*.so 2>/dev/null | sort -V -r); do
        # `|| true`: a name without a version (libLLVM.so) must not end the
        # script under `pipefail`.
        v="$(basename "$lib" | grep -o '[0-9][0-9]*' | head -1 || true)"
        if [ "${v:-0}" -ge 16 ]; then
            export DRJIT_LIBLLVM_PATH="$lib"
            break
        fi
    done
    if [ -z "${DRJIT_LIBLLVM_PATH:-}" ]; then
        echo "compare-mitsuba.sh: no libLLVM >= 16 found for Mitsuba's llvm_ad_rgb variant;" \
            "install one (apt-get install libllvm19) or set DRJIT_LIBLLVM_PATH" >&2
        exit 2
    fi
fi

eclat="$repo/target/release/eclat"
if [ "${1:-}" = "--native" ]; then
    shift
    (cd "$repo" && RUSTFLAGS="-C target-cpu=native" CARGO_TARGET_DIR="$repo/target/native" cargo build --release --quiet)
    eclat="$repo/target/native/release/eclat"
else
    (cd "$repo" && cargo build --release --quiet)
fi
exec "$venv/bin/python" "$repo/bench/compare_mitsuba.py" \
    --eclat "$eclat" --python "$venv/bin/python" --scenes "$scenes" "$@"
