#!/usr/bin/env bash
# Codec peer comparison on tests/data/real/livox_frame.pcd, one core, one table (see codec_peers.py).
#
#   bench/codec_peers.sh [--input FILE] [--repeat N]
#
# Makes a venv outside the repo ($SITETWIN_BENCH_VENV, default ~/.cache/sitetwin/bench-venv) with DracoPy,
# laspy[lazrs] and numpy, builds `sitetwin` in release if needed, and pins the run to core 0 with taskset.
set -euo pipefail
cd "$(dirname "$0")/.."

venv="${SITETWIN_BENCH_VENV:-$HOME/.cache/sitetwin/bench-venv}"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
if ! "$venv/bin/python" -c "import DracoPy, laspy, lazrs, numpy" 2>/dev/null; then
    "$venv/bin/pip" install --quiet DracoPy "laspy[lazrs]" numpy
fi

bin="${CARGO_TARGET_DIR:-target}/release/sitetwin"
if [ ! -x "$bin" ]; then
    cargo build --release --locked -p sitetwin
fi

pin=()
if command -v taskset >/dev/null; then
    pin=(taskset -c 0)
fi
exec "${pin[@]}" "$venv/bin/python" bench/codec_peers.py --sitetwin "$bin" "$@"
