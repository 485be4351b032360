#!/usr/bin/env bash
# The GPU crowd's frame time on this machine's GPU (a few minutes): `crowd --gpu` with 10,000
# bodies on the shared-mesh path, static, walking on the crowd animation path and walking through
# Bevy's AnimationPlayer (joint entities), release build, no vsync; prints two lines per run
# (mean and slowest frame, this crate's systems, the crowd animation's share, startup to the
# first full frame; the median frame).
# Without a display it runs under xvfb-run. `COUNT=N` and `FRAMES=N` change the defaults.
set -euo pipefail
cd "$(dirname "$0")/.."
count="${COUNT:-10000}"
frames="${FRAMES:-300}"
cargo build --release --example crowd
wrap=()
if [ -z "${DISPLAY:-}" ]; then
    command -v xvfb-run >/dev/null || { echo "no display and no xvfb-run (apt-get install xvfb xauth)" >&2; exit 1; }
    wrap=(xvfb-run -a -s "-screen 0 1280x720x24")
fi
export BEVY_ASSET_ROOT="$PWD"
for extra in "" "--animate" "--animate --joint-entities"; do
    echo "== crowd --gpu --count $count $extra"
    # shellcheck disable=SC2086
    "${wrap[@]}" target/release/examples/crowd --gpu --count "$count" $extra --budget "$count" \
        --no-vsync --time-frames "$frames" 2>/dev/null | grep -E "bodies,|^median"
done
