#!/usr/bin/env bash
# tests/gui/bench_gui.sh: rtp-viewer's responsiveness on the real pipeline
# (Xvfb, 2 raycasters, the 256x256x128 head phantom, 512x512 window): GUI
# redraws/s and preview frames/s during a 5 s drag, and the median latency
# of previews and full frames. Target: >= 30 redraws/s whatever the render
# rate. Prints "gui-bench: key value" lines; non-zero if the target fails.
set -u
root=$(cd "$(dirname "$0")/../.." && pwd)
B=${RTP_BIN:-$root/bin}
T=$(mktemp -d /tmp/rtp-gui-bench.XXXXXX)
SESSION=guibench$$
PIDS=()
XVFB_PID=
cleanup() {
    for p in "${PIDS[@]}" $XVFB_PID; do kill "$p" 2>/dev/null; done
    for p in "${PIDS[@]}" $XVFB_PID; do wait "$p" 2>/dev/null; done
    rm -rf "$T"
}
trap cleanup EXIT
. "$root/tests/gui/xvfb.sh"
xvfb_start /dev/null 800x600x24 $(seq 71 79)
[ -n "$XVFB_PID" ] || { echo "gui-bench: no free display" >&2; exit 1; }

"$B/rtp-phantom" --kind head --type u8 --out "$T/head.dat" --quiet || exit 1
E=ipc://$T
ST=$T/stats
"$B/rtp-viewer" --pub $E/pub --frame-ep $E/frames --ctl $E/ctl --loader $E/loader \
    -r 2 -w 512x512 --stats-file "$ST" --timeout-ms 60000 >"$T/viewer.log" 2>&1 &
PIDS+=($!)
"$B/rtp-loader" --bind $E/loader --ctl $E/ctl --session $SESSION "$T/head.dat" \
    >"$T/loader.log" 2>&1 &
PIDS+=($!)
"$B/rtp-compositor" --framereq $E/pub --bind $E/framelets --frame $E/frames \
    --ctl $E/ctl >"$T/compositor.log" 2>&1 &
PIDS+=($!)
for r in 0 1; do
    "$B/rtp-raycaster" --rank $r --loader $E/loader --framereq $E/pub \
        --framelet $E/framelets --ctl $E/ctl >"$T/raycaster$r.log" 2>&1 &
    PIDS+=($!)
done

stat_of() { awk -v k="$1" '$1 == k { print $2; exit }' "$ST" 2>/dev/null; }
for _ in $(seq 600); do
    [ "$(stat_of frames_shown)" -ge 1 ] 2>/dev/null && break
    sleep 0.1
done
[ "$(stat_of frames_shown)" -ge 1 ] 2>/dev/null || { echo "gui-bench: no first frame" >&2; tail -3 "$T"/*.log; exit 1; }
WID=$(xdotool search --name '^rtp-viewer$' | head -1)
sleep 2
t0=$(stat_of elapsed_s); r0=$(stat_of redraws); f0=$(stat_of frames_shown)
xdotool mousemove --window "$WID" 256 300 mousedown 1
end=$((SECONDS + 5))
x=256
while [ $SECONDS -lt $end ]; do
    x=$(( (x + 4) % 400 + 56 ))
    xdotool mousemove --window "$WID" $x 300
    sleep 0.02
done
sleep 0.3
t1=$(stat_of elapsed_s); r1=$(stat_of redraws); f1=$(stat_of frames_shown)
xdotool mouseup 1
sleep 3
lp=$(stat_of latency_preview_ms)
for k in 1 2 3 4 5; do xdotool key c; sleep 2.5; done
lf=$(stat_of latency_full_ms)
rate=$(awk -v a="$r0" -v b="$r1" -v s="$t0" -v e="$t1" 'BEGIN { printf "%.1f", (b - a) / (e - s) }')
prev=$(awk -v a="$f0" -v b="$f1" -v s="$t0" -v e="$t1" 'BEGIN { printf "%.2f", (b - a) / (e - s) }')
echo "gui-bench: machine $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg)"
echo "gui-bench: redraws_per_s_while_dragging $rate (target >= 30)"
echo "gui-bench: preview_frames_per_s 128x128 $prev"
echo "gui-bench: preview_latency_ms_median $lp"
echo "gui-bench: full_latency_ms_median 512x512 $lf"
awk "BEGIN { exit !($rate >= 30) }"
