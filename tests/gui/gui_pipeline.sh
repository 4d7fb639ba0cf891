#!/usr/bin/env bash
# tests/gui/gui_pipeline.sh: rtp-viewer under Xvfb on the real pipeline
# (rtp-loader + rtp-raycaster + rtp-compositor on a 64^3 head phantom):
# the picture appears, a drag rotates it, the isovalue slider changes it,
# a second, translucent surface added with `a` changes it and at opacity 0
# leaves it as before, object space renders (two surfaces) without
# restarting, and nothing is left behind.
set -u
# shellcheck source=tests/lib/tap.sh
. "$(dirname "$0")/../lib/tap.sh"
B=${RTP_BIN:?RTP_BIN not set}
T=${RTP_TMP:-/tmp}/guip.$$
SESSION=guitest$$
mkdir -p "$T"
PIDS=()
XVFB_PID=

cleanup() {
    for p in "${PIDS[@]}" $XVFB_PID; do kill "$p" 2>/dev/null; done
    for p in "${PIDS[@]}" $XVFB_PID; do wait "$p" 2>/dev/null; done
    [ -n "${KEEP:-}" ] || rm -rf "$T"
}
trap cleanup EXIT

# Mesa's DRI driver, unloaded at exit, leaks 112 bytes LeakSanitizer cannot
# name ("<unknown module>"); under a sanitizer build keep ASan and UBSan on
# for the viewer but leave the leak check out, and say so.
if [[ $B == *bin-san* ]]; then
    export LSAN_OPTIONS=detect_leaks=0
    skip "LeakSanitizer for the GUI processes (Mesa DRI leak at exit); ASan/UBSan stay on"
fi

for p in rtp-loader rtp-raycaster rtp-compositor rtp-phantom rtp-viewer; do
    if [ ! -x "$B/$p" ]; then
        fail "$B/$p is built"
        exit 1
    fi
done

. "$(dirname "$0")/xvfb.sh"
xvfb_start "$T/xvfb.log" 640x480x24 $(seq 81 89) $(seq 181 189)
if [ -z "$XVFB_PID" ]; then
    fail "Xvfb started on a free display"
    exit 1
fi

"$B/rtp-phantom" --kind head --sizes 64x64x64 --type u8 --out "$T/head.dat" --quiet
E=ipc://$T
ST=$T/stats
TR=$T/trace
"$B/rtp-viewer" --pub $E/pub --frame-ep $E/frames --ctl $E/ctl --loader $E/loader \
    -r 1 -w 160x160 --iso 34 --stats-file "$ST" --trace-file "$TR" \
    --screenshot-dir "$T" --timeout-ms 60000 >"$T/viewer.log" 2>&1 &
VIEW_PID=$!; PIDS+=($VIEW_PID)
"$B/rtp-loader" --bind $E/loader --ctl $E/ctl --session $SESSION -q true \
    "$T/head.dat" >"$T/loader.log" 2>&1 &
PIDS+=($!)
"$B/rtp-compositor" --framereq $E/pub --bind $E/framelets --frame $E/frames \
    --ctl $E/ctl >"$T/compositor.log" 2>&1 &
PIDS+=($!)
"$B/rtp-raycaster" --rank 0 --loader $E/loader --framereq $E/pub \
    --framelet $E/framelets --ctl $E/ctl >"$T/raycaster.log" 2>&1 &
PIDS+=($!)

stat_of() { awk -v k="$1" '$1 == k { $1 = ""; sub(/^ /, ""); print; exit }' "$ST" 2>/dev/null; }
wait_stat() {
    local key=$1 cond=$2 tries=${3:-100}
    for _ in $(seq "$tries"); do
        v=$(stat_of "$key")
        [ -n "$v" ] && awk -v v="$v" "BEGIN { exit !($cond) }" && return 0
        sleep 0.1
    done
    return 1
}
last_req() { tail -1 "$TR" | tr ' ' '\n' | sed -n "s/^$1=//p"; }
settle() {
    for _ in $(seq 150); do
        sleep 0.3
        [ "$(stat_of frame_id)" = "$(last_req frame)" ] && [ "$(stat_of in_flight)" = 0 ] && return 0
    done
    return 1
}
shot() {
    local n; n=$(stat_of screenshots)
    xdotool key s
    wait_stat screenshots "v > $n" 50 || return 1
    cp "$(stat_of last_shot)" "$T/$1.png"
}

if ! check "the real pipeline's first frame reaches the viewer" wait_stat frames_shown "v >= 1" 600; then
    tail -5 "$T"/*.log
    exit 1
fi
WID=$(xdotool search --name '^rtp-viewer$' | head -1)
xdotool windowfocus --sync "$WID" 2>/dev/null || xdotool windowfocus "$WID"
xdotool mousemove --window "$WID" 80 110
settle
xdotool key m
wait_stat gui_visible "v == 0" 30
shot a
n=$("$B/rtp-gui-png" unlike "$T/a.png" 0 0 160 160)
check "the head is on screen ($n pixels unlike the corner)" test "${n:-0}" -gt 2000
check "the frame is degraded-free and 160x160" \
    test "$(stat_of degraded) $(stat_of frame_w)x$(stat_of frame_h)" = "0 160x160"

xdotool mousemove --window "$WID" 80 80 mousedown 1
for y in 88 96 104 112 120; do xdotool mousemove --window "$WID" 80 $y; sleep 0.05; done
sleep 0.2
xdotool mouseup 1
settle
shot b
n=$("$B/rtp-gui-png" diff "$T/a.png" "$T/b.png")
check "a vertical drag rotates the head ($n pixels change)" test "${n:-0}" -gt 1000
check "back at full resolution after the drag, not degraded" \
    test "$(last_req flags) $(stat_of frame_w) $(stat_of degraded)" = "0 160 0"
n=$("$B/rtp-gui-png" unlike "$T/b.png" 0 0 160 160)
check "the rotated head is on screen ($n pixels unlike the corner)" test "${n:-0}" -gt 2000

xdotool key m
wait_stat gui_visible "v == 1" 30
read -r sx sy sw sh <<<"$(stat_of slider_iso)"
xdotool mousemove --window "$WID" $(awk -v x="$sx" -v w="$sw" 'BEGIN { printf "%d", x + 0.6 * w }') \
    $(awk -v y="$sy" 'BEGIN { printf "%d", y + 4 }') click 1
xdotool mousemove --window "$WID" 80 110
settle
xdotool key m
wait_stat gui_visible "v == 0" 30
shot c
iso=$(last_req iso)
n=$("$B/rtp-gui-png" diff "$T/b.png" "$T/c.png")
check "the iso slider (iso $iso) changes the picture ($n pixels)" test "${n:-0}" -gt 500
check "the iso frame is complete" test "$(stat_of degraded)" = 0

# a second surface from the keyboard: translucent over the first, then at
# opacity 0 the picture of the first alone
xdotool key a
settle
shot d
n=$("$B/rtp-gui-png" diff "$T/c.png" "$T/d.png")
check "a adds a translucent surface (nsurf $(last_req nsurf), opacity $(last_req opacity)): the picture changes ($n pixels)" \
    test "$(last_req nsurf)" = 2 -a "${n:-0}" -gt 500
check "the two-surface frame is complete" test "$(stat_of degraded)" = 0
xdotool key Down Down Down Down Down Down
settle
shot e
n=$("$B/rtp-gui-png" diff "$T/c.png" "$T/e.png")
check "Down to opacity 0 ($(last_req opacity)) gives the first surface's picture again ($n pixels differ)" \
    test "$(last_req opacity)" = "1.000,0.000" -a "${n:-1}" -eq 0
xdotool key Up Up Up Up Up Up
settle
shot d2

xdotool key t
settle
check "object space without restarting the raycaster" \
    test "$(last_req decomp) $(stat_of degraded)" = "object 0"
shot f
n=$("$B/rtp-gui-png" far "$T/d2.png" "$T/f.png" 2)
check "object space shows the two surfaces as screen space does ($n pixels more than 2/255 apart)" \
    test "$(last_req nsurf) $(last_req opacity)" = "2 1.000,0.300" -a "${n:-99}" -le 25

xdotool key q
for _ in $(seq 30); do kill -0 $VIEW_PID 2>/dev/null || break; sleep 0.1; done
wait $VIEW_PID; rc=$?
check "q quits with status 0" test $rc -eq 0
for p in "${PIDS[@]}"; do kill "$p" 2>/dev/null; done
for p in "${PIDS[@]}"; do wait "$p" 2>/dev/null; done
PIDS=()
left=$(ls /dev/shm 2>/dev/null | grep -c "$SESSION")
check "no shared-memory segment left behind" test "$left" -eq 0
