#!/usr/bin/env bash
# tests/gui/gui.sh: rtp-viewer under Xvfb, driven with real input events
# (xdotool), against a fake pipeline (tests/gui/fake_pipeline.c): rotate,
# sliders, navigator, keys, screenshots, resize, previews while dragging,
# degraded and disconnected marks, redraw rate with a 1 frame/s pipeline.
set -u
# shellcheck source=tests/lib/tap.sh
. "$(dirname "$0")/../lib/tap.sh"
B=${RTP_BIN:?RTP_BIN not set}
T=${RTP_TMP:-/tmp}/gui.$$
mkdir -p "$T"
XVFB_PID= FAKE_PID= VIEW_PID=

cleanup() {
    for p in $VIEW_PID $FAKE_PID $XVFB_PID; do
        kill "$p" 2>/dev/null
    done
    for p in $VIEW_PID $FAKE_PID $XVFB_PID; do
        wait "$p" 2>/dev/null
    done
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

for tool in Xvfb xdotool; do
    if ! command -v $tool >/dev/null; then
        fail "$tool is installed (Debian xvfb, xdotool)"
        exit 1
    fi
done

# ---- command line ----------------------------------------------------------
out=$("$B/rtp-viewer" --help 2>&1); rc=$?
check "--help exits 0 and lists the flags" \
    test $rc -eq 0 -a -n "$(grep -e '--stats-file' <<<"$out")"
err=$("$B/rtp-viewer" --pub ipc://$T/a --frame-ep ipc://$T/b --ctl ipc://$T/c \
      --loader ipc://$T/d --nth 9 2>&1); rc=$?
check "a bad --nth is refused naming flag and value" \
    test $rc -ne 0 -a -n "$(grep -e "--nth '9'" <<<"$err")"
err=$("$B/rtp-viewer" --pub ipc://$T/a 2>&1); rc=$?
check "missing endpoints are refused" test $rc -ne 0 -a -n "$(grep required <<<"$err")"

err=$(env -u DISPLAY "$B/rtp-viewer" --pub ipc://$T/a --frame-ep ipc://$T/b \
      --ctl ipc://$T/c --loader ipc://$T/d 2>&1); rc=$?
check "without a display: a clear error, status $rc" \
    test $rc -ne 0 -a -n "$(grep DISPLAY <<<"$err")"
rm -f "$T"/a "$T"/b "$T"/c

# ---- X server ----------------------------------------------------------------
. "$(dirname "$0")/xvfb.sh"
xvfb_start "$T/xvfb.log" 640x480x24 $(seq 91 99) $(seq 191 199)
if [ -z "$XVFB_PID" ]; then
    fail "Xvfb started on a free display"
    exit 1
fi

EPS="--pub ipc://$T/pub --frame-ep ipc://$T/frames --ctl ipc://$T/ctl --loader ipc://$T/loader"
FEPS="--framereq ipc://$T/pub --frame ipc://$T/frames --ctl ipc://$T/ctl --loader ipc://$T/loader"
ST=$T/stats
TR=$T/trace

start_fake() {
    "$B/rtp-gui-fake-pipeline" $FEPS --ranks 2 "$@" >"$T/fake.log" 2>&1 &
    FAKE_PID=$!
}
stop_fake() {
    kill $FAKE_PID 2>/dev/null; wait $FAKE_PID 2>/dev/null; FAKE_PID=
}

stat_of() { awk -v k="$1" '$1 == k { $1 = ""; sub(/^ /, ""); print; exit }' "$ST" 2>/dev/null; }
# waits until `stat_of KEY` satisfies the awk condition on v, e.g. "v >= 1"
wait_stat() {
    local key=$1 cond=$2 tries=${3:-100}
    for _ in $(seq "$tries"); do
        v=$(stat_of "$key")
        [ -n "$v" ] && awk -v v="$v" "BEGIN { exit !($cond) }" && return 0
        sleep 0.1
    done
    return 1
}
# the field KEY= of the last FRAME_REQ traced
last_req() { tail -1 "$TR" | tr ' ' '\n' | sed -n "s/^$1=//p"; }
# until the newest FRAME_REQ's frame is on screen and nothing is in flight
settle() {
    for _ in $(seq 80); do
        sleep 0.3
        local want; want=$(last_req frame)
        [ "$(stat_of frame_id)" = "$want" ] && [ "$(stat_of in_flight)" = 0 ] && return 0
    done
    return 1
}
shot() { # shot NAME: the viewer's own screenshot key
    local n; n=$(stat_of screenshots)
    xdotool key s
    wait_stat screenshots "v > $n" 50 || return 1
    cp "$(stat_of last_shot)" "$T/$1.png"
}
pngdiff() { "$B/rtp-gui-png" diff "$@"; }
num_close() { awk -v a="$1" -v b="$2" -v t="$3" 'BEGIN { d = a - b; if (d < 0) d = -d; exit !(d <= t) }'; }
# eye - center, its length, yaw (about +Z) and height, from the last request
cam_of_last() {
    local e c
    e=$(last_req eye); c=$(last_req center)
    awk -v e="$e" -v c="$c" 'BEGIN { split(e, E, ","); split(c, C, ",");
        x = E[1] - C[1]; y = E[2] - C[2]; z = E[3] - C[3];
        printf "%.6f %.6f %.6f %.6f %.6f %.6f\n", sqrt(x*x + y*y + z*z), atan2(x, -y), E[3], C[1], C[2], C[3] }'
}

# ---- no pipeline: the handshake times out naming who is missing --------------
t0=$SECONDS
err=$(timeout 20 "$B/rtp-viewer" $EPS -r 2 -w 128x128 --timeout-ms 1500 2>&1); rc=$?
check "no pipeline: non-zero exit ($rc) after the timeout, not a hang" \
    test $rc -ne 0 -a $rc -ne 124 -a $((SECONDS - t0)) -lt 10
check "and the message names the missing stages" \
    test -n "$(grep 'not ready' <<<"$err" | grep loader | grep compositor | grep 'rank 1')"

# ---- phase 1: a fast fake pipeline -------------------------------------------
echo keep >"$T/rtp-viewer-0000.png" # an earlier run's screenshot
start_fake
"$B/rtp-viewer" $EPS -r 2 -w 256x256 --stats-file "$ST" --trace-file "$TR" \
    --screenshot-dir "$T" --timeout-ms 15000 >"$T/viewer.log" 2>&1 &
VIEW_PID=$!
check "the viewer shows its first frame" wait_stat frames_shown "v >= 1" 150
WID=$(xdotool search --name '^rtp-viewer$' | head -1)
check "the window exists (xdotool finds it)" test -n "$WID"
xdotool windowfocus --sync "$WID" 2>/dev/null || xdotool windowfocus "$WID"
check "the first FRAME_REQ asks for the window size 256x256" \
    test "$(last_req w)x$(last_req h)" = 256x256
check "the frame shown is 256x256" test "$(stat_of frame_w)x$(stat_of frame_h)" = 256x256
check "two raycasters get two tiles" test "$(last_req nassign)" = 2

# -- m hides and shows the GUI
xdotool mousemove --window "$WID" 128 130
settle
shot gui_on
check "the first screenshot skips an earlier run's file" \
    test "$(cat "$T/rtp-viewer-0000.png")" = keep -a "$(stat_of last_shot)" = "$T/rtp-viewer-0001.png"
xdotool key m
wait_stat gui_visible "v == 0" 30
shot gui_off
xdotool key m
wait_stat gui_visible "v == 1" 30
shot gui_on2
n_sl=$(pngdiff "$T/gui_on.png" "$T/gui_off.png" 0 0 160 85)
n_nav=$(pngdiff "$T/gui_on.png" "$T/gui_off.png" 170 0 86 86)
n_info=$(pngdiff "$T/gui_on.png" "$T/gui_off.png" 0 172 200 84)
n_pic=$(pngdiff "$T/gui_on.png" "$T/gui_off.png" 60 100 140 65)
check "m hides the sliders ($n_sl pixels change)" test "${n_sl:-0}" -gt 500
check "m hides the navigator ($n_nav pixels change)" test "${n_nav:-0}" -gt 300
check "m hides the information ($n_info pixels change)" test "${n_info:-0}" -gt 300
check "m leaves the picture alone ($n_pic pixels change)" test "${n_pic:-1}" -eq 0
n_back=$(pngdiff "$T/gui_on.png" "$T/gui_on2.png" 0 0 160 85)
check "m again shows the same sliders ($n_back pixels differ)" test "${n_back:-1}" -eq 0

# -- dragging rotates, with previews while dragging
read -r d0 yaw0 ez0 _ <<<"$(cam_of_last)"
n0=$(wc -l <"$TR")
xdotool mousemove --window "$WID" 128 130 mousedown 1
for x in 136 144 152 160 168 176 184 192; do
    xdotool mousemove --window "$WID" $x 130; sleep 0.05
done
sleep 0.3
xdotool mouseup 1
settle
read -r d1 yaw1 ez1 _ <<<"$(cam_of_last)"
dyaw=$(awk -v a="$yaw0" -v b="$yaw1" 'BEGIN { d = b - a; pi = 3.14159265;
    while (d > pi) d -= 2 * pi; while (d < -pi) d += 2 * pi; printf "%.4f", d }')
check "a 64 px drag right turns the camera by -45 deg about the centre (got $dyaw rad)" \
    num_close "$dyaw" -0.7854 0.02
check "the drag keeps the eye's distance ($d0 -> $d1) and height ($ez0 -> $ez1)" \
    bash -c "$(declare -f num_close); num_close $d0 $d1 0.01 && num_close $ez0 $ez1 0.01"
during=$(tail -n +$((n0 + 1)) "$TR" | head -n -1)
check "previews while dragging: RTP_FRAME_LOWRES at 64x64" \
    test -n "$(grep 'flags=2' <<<"$during" | grep 'w=64 h=64')"
check "full resolution once the drag stops" \
    test "$(last_req flags) $(last_req w)x$(last_req h)" = "0 256x256"
shot rotated
n=$(pngdiff "$T/gui_on.png" "$T/rotated.png" 60 100 140 65)
check "the picture changes after the drag ($n pixels)" test "${n:-0}" -gt 1000

# -- the isovalue slider
read -r sx sy sw sh <<<"$(stat_of slider_iso)"
cx=$(awk -v x="$sx" -v w="$sw" 'BEGIN { printf "%d", x + 0.75 * w }')
cy=$(awk -v y="$sy" -v h="$sh" 'BEGIN { printf "%d", y + h / 2 }')
want=$(awk -v x="$sx" -v w="$sw" -v c="$cx" 'BEGIN { printf "%.3f", 255 * (c - x) / w }')
xdotool mousemove --window "$WID" "$cx" "$cy" click 1
settle
iso=$(last_req iso)
check "clicking the iso slider at 75% sets iso $want in the FRAME_REQ (got $iso)" \
    num_close "$iso" "$want" 0.01
shot iso
n=$(pngdiff "$T/rotated.png" "$T/iso.png" 60 100 140 65)
check "the picture changes with the isovalue ($n pixels)" test "${n:-0}" -gt 200
iso2=$(stat_of iso)
check "the stats file agrees with the FRAME_REQ's iso" num_close "$iso2" "$iso" 0.001

# -- the navigator: drag the X axis of the blue box
read -r ax0 ay0 ax1 ay1 alen <<<"$(stat_of nav_axis_x)"
o0=$(last_req origin)
read -r px py dx dy want_o <<<"$(awk -v x0="$ax0" -v y0="$ay0" -v x1="$ax1" -v y1="$ay1" \
    -v L="$alen" -v o="${o0%%,*}" 'BEGIN {
    vx = x1 - x0; vy = y1 - y0; l = sqrt(vx*vx + vy*vy);
    px = int(x0 + 0.8 * vx + 0.5); py = int(y0 + 0.8 * vy + 0.5);
    dx = int(8 * vx / l + (vx < 0 ? -0.5 : 0.5)); dy = int(8 * vy / l + (vy < 0 ? -0.5 : 0.5));
    n = o + (dx * vx + dy * vy) / (l * l) * L; if (n > 32) n = 32; if (n < 0) n = 0;
    printf "%d %d %d %d %d\n", px, py, dx, dy, int(n + 0.5) }')"
xdotool mousemove --window "$WID" "$px" "$py" mousedown 1
xdotool mousemove --window "$WID" $((px + dx / 2)) $((py + dy / 2))
sleep 0.05
xdotool mousemove --window "$WID" $((px + dx)) $((py + dy))
sleep 0.2
xdotool mouseup 1
settle
o1=$(last_req origin)
check "dragging the navigator's X axis moves the region along X ($o0 -> $o1, want x=$want_o)" \
    test "$o1" = "$want_o,${o0#*,}"
shot nav
n=$(pngdiff "$T/iso.png" "$T/nav.png" 60 100 140 65)
check "the picture follows the region ($n pixels)" test "${n:-0}" -gt 200

# -- X size slider and the intersection slider
read -r sx sy sw sh <<<"$(stat_of slider_size_y)"
cx=$(awk -v x="$sx" -v w="$sw" 'BEGIN { printf "%d", x + 0.25 * w }')
want=$(awk -v x="$sx" -v w="$sw" -v c="$cx" 'BEGIN { printf "%d", 1 + 63 * (c - x) / w + 0.5 }')
xdotool mousemove --window "$WID" "$cx" $(awk -v y="$sy" 'BEGIN { printf "%d", y + 4 }') click 1
settle
sz=$(last_req size)
check "the Y size slider at 25% sets the region's Y size to $want (got $sz)" \
    test "$(cut -d, -f2 <<<"$sz")" = "$want"
read -r sx sy sw sh <<<"$(stat_of slider_nth)"
xdotool mousemove --window "$WID" $(awk -v x="$sx" -v w="$sw" 'BEGIN { printf "%d", x + w - 1 }') \
    $(awk -v y="$sy" 'BEGIN { printf "%d", y + 4 }') click 1
settle
check "the intersection slider at its end asks for the 8th hit" test "$(last_req nth)" = 8

# -- keys: iso steps, intersection, shading, decomposition, zoom, pan, help
xdotool mousemove --window "$WID" 128 130
iso0=$(last_req iso)
xdotool key Right Right Right
settle
check "3 x Right raises iso by 3% of the range ($iso0 -> $(last_req iso))" \
    num_close "$(last_req iso)" "$(awk -v a="$iso0" 'BEGIN { print a + 0.03 * 255 }')" 0.01
xdotool key bracketleft bracketleft
settle
check "[ twice goes from the 8th to the 6th intersection" test "$(last_req nth)" = 6
xdotool key c
settle
check "c switches the shading to normals" test "$(last_req shade)" = normals
xdotool key t
settle
check "t switches to object space without a restart (2 bricks)" \
    test "$(last_req decomp) $(last_req nassign)" = "object 2"
read -r d0 _ _ cx0 cy0 cz0 <<<"$(cam_of_last)"
xdotool click 4
settle
read -r d1 _ _ <<<"$(cam_of_last)"
ratio=$(awk -v a="$d0" -v b="$d1" 'BEGIN { printf "%.4f", b / a }')
check "the wheel zooms in by 0.9 per click (got $ratio)" num_close "$ratio" 0.9 0.002
xdotool mousemove --window "$WID" 128 130 mousedown 3
xdotool mousemove --window "$WID" 138 130; sleep 0.05
xdotool mousemove --window "$WID" 148 130; sleep 0.2
xdotool mouseup 3
settle
read -r d2 _ _ cx1 cy1 cz1 <<<"$(cam_of_last)"
moved=$(awk -v a="$cx0,$cy0,$cz0" -v b="$cx1,$cy1,$cz1" 'BEGIN { split(a, A, ","); split(b, B, ",");
    printf "%.4f", sqrt((A[1]-B[1])^2 + (A[2]-B[2])^2 + (A[3]-B[3])^2) }')
check "a right drag pans: the centre moves ($moved) at the same distance" \
    bash -c "$(declare -f num_close); awk 'BEGIN { exit !($moved > 0.5) }' && num_close $d1 $d2 0.01"
shot nohelp
xdotool key h
wait_stat help_visible "v == 1" 30
shot help
n=$(pngdiff "$T/nohelp.png" "$T/help.png" 60 100 140 65)
check "h shows the key help over the picture ($n pixels)" test "${n:-0}" -gt 500
xdotool key h
wait_stat help_visible "v == 0" 30

# -- several surfaces: a, x, Tab, 1-4, p, up/down, the opacity slider, the
#    knobs on the iso track, the info block
xdotool mousemove --window "$WID" 128 130
field() { tr ',' '\n' <<<"$1" | sed -n "$2p"; } # field LIST K: the K-th (1-based)
pix() { "$B/rtp-gui-png" pixel "$@" | awk '{ printf "%02x%02x%02x\n", $1, $2, $3 }'; }
# the swatch of surface K (1-based) of N in the info block: "x y"
swatch_xy() {
    read -r ix iy iw ih <<<"$(stat_of info)"
    awk -v x="$ix" -v y="$iy" -v h="$ih" -v k="$1" -v n="$2" \
        'BEGIN { printf "%d %d\n", x + 1, y + h - 10 * (7 + n) + 10 * (6 + k) + 3 }'
}
settle
isoA=$(last_req iso); colA=$(last_req color)
check "one surface to start with: nsurf=1, opacity 1" \
    test "$(last_req nsurf) $(last_req opacity)" = "1 1.000"
shot surf1
xdotool key a
settle
check "a adds a surface: the FRAME_REQ carries nsurf=2" test "$(last_req nsurf)" = 2
want=$(awk -v a="$isoA" 'BEGIN { printf "%.4f", (a > 127.5) ? a / 2 : (a + 255) / 2 }')
check "the first keeps iso $isoA and opacity 1, the new one goes into the widest gap ($want)" \
    bash -c "$(declare -f num_close); num_close $(field "$(last_req iso)" 1) $isoA 0.0001 &&
        num_close $(field "$(last_req iso)" 2) $want 0.01 && test $(field "$(last_req opacity)" 1) = 1.000"
colB=$(field "$(last_req color)" 2)
check "the new one is selected, at opacity 0.3, in another palette colour ($colA, $colB)" \
    test "$(stat_of surf_sel) $(field "$(last_req opacity)" 2)" = "1 0.300" -a "$colB" != "$colA"
shot surf2
n=$(pngdiff "$T/surf1.png" "$T/surf2.png" 60 100 140 65)
check "the picture changes with the second surface ($n pixels)" test "${n:-0}" -gt 200
read -r wx wy <<<"$(swatch_xy 2 2)"
check "the info block lists surface 2 with a swatch of its colour" \
    test "$(pix "$T/surf2.png" "$wx" "$wy")" = "$colB"
read -r sx sy sw sh <<<"$(stat_of slider_iso)"
kx=$(awk -v x="$sx" -v w="$sw" -v v="$want" 'BEGIN { printf "%d", x + w * v / 255 }')
check "the iso track has a knob in surface 2's colour at its isovalue" \
    test "$(pix "$T/surf2.png" "$kx" $(awk -v y="$sy" 'BEGIN { printf "%d", y + 4 }'))" = "$colB"

read -r sx sy sw sh <<<"$(stat_of slider_opacity)"
cx=$(awk -v x="$sx" -v w="$sw" 'BEGIN { printf "%d", x + 0.5 * w }')
want=$(awk -v x="$sx" -v w="$sw" -v c="$cx" 'BEGIN { printf "%.3f", (c - x) / w }')
xdotool mousemove --window "$WID" "$cx" $(awk -v y="$sy" 'BEGIN { printf "%d", y + 4 }') click 1
xdotool mousemove --window "$WID" 128 130
settle
check "the opacity slider at 50% sets the selected surface's opacity to $want ($(last_req opacity))" \
    bash -c "$(declare -f num_close); num_close $(field "$(last_req opacity)" 2) $want 0.001 &&
        test $(field "$(last_req opacity)" 1) = 1.000"
op=$(field "$(last_req opacity)" 2)
xdotool key Up Up
settle
check "2 x Up raises that opacity by 0.1 ($op -> $(field "$(last_req opacity)" 2))" \
    num_close "$(field "$(last_req opacity)" 2)" "$(awk -v a="$op" 'BEGIN { print a + 0.1 }')" 0.006

iso2=$(field "$(last_req iso)" 2)
read -r sx sy sw sh <<<"$(stat_of slider_iso)"
kx=$(awk -v x="$sx" -v w="$sw" -v v="$isoA" 'BEGIN { printf "%d", x + w * v / 255 + 0.5 }')
want=$(awk -v x="$sx" -v w="$sw" -v c=$((kx + 10)) 'BEGIN { printf "%.4f", 255 * (c - x) / w }')
ky=$(awk -v y="$sy" 'BEGIN { printf "%d", y + 4 }')
xdotool mousemove --window "$WID" "$kx" "$ky" mousedown 1
xdotool mousemove --window "$WID" $((kx + 5)) "$ky"; sleep 0.05
xdotool mousemove --window "$WID" $((kx + 10)) "$ky"; sleep 0.2
xdotool mouseup 1
xdotool mousemove --window "$WID" 128 130
settle
check "grabbing surface 1's knob selects it and drags its iso to $want ($(last_req iso))" \
    bash -c "$(declare -f num_close); test $(stat_of surf_sel) = 0 &&
        num_close $(field "$(last_req iso)" 1) $want 0.01 && num_close $(field "$(last_req iso)" 2) $iso2 0.0001"
isoA=$(field "$(last_req iso)" 1)

xdotool key Tab
wait_stat surf_sel "v == 1" 30
xdotool key p
settle
colC=$(field "$(last_req color)" 2)
check "Tab selects surface 2, p gives it the next palette colour ($colB -> $colC)" \
    test "$colC" != "$colB" -a "$(field "$(last_req color)" 1)" = "$colA"

xdotool key a a
settle
check "up to 4 surfaces" test "$(last_req nsurf)" = 4
shot surf4
read -r wx wy <<<"$(swatch_xy 4 4)"
check "the info block lists all 4, the 4th with its colour's swatch" \
    test "$(pix "$T/surf4.png" "$wx" "$wy")" = "$(field "$(last_req color)" 4)"
n0=$(wc -l <"$TR")
xdotool key a
sleep 0.5
check "a 5th is refused with a message, no FRAME_REQ" \
    bash -c "grep -q 'no surface added: at most 4' '$T/viewer.log' && test \$(wc -l <'$TR') = $n0 && test $(stat_of nsurf) = 4"
before=$(last_req iso)
xdotool key 2 x
settle
check "2 then x removes surface 2, the others keep their order" \
    test "$(last_req nsurf) $(last_req iso)" = \
    "3 $(field "$before" 1),$(field "$before" 3),$(field "$before" 4)"
xdotool key 3 x x x
settle
check "3 x x x: back to surface 1 alone (the last one stays)" \
    test "$(last_req nsurf) $(last_req iso) $(last_req opacity) $(last_req color)" = \
    "1 $isoA 1.000 $colA"

# -- resizing the window resizes the frames
xdotool windowsize "$WID" 320 200
wait_stat fb_w "v == 320" 50
settle
check "after a resize the FRAME_REQ asks for 320x200" \
    test "$(last_req w)x$(last_req h)" = 320x200
check "and the frame shown is 320x200" \
    test "$(stat_of frame_w)x$(stat_of frame_h)" = 320x200
shot resized
check "the screenshot is a 320x200 PNG" \
    test "$("$B/rtp-gui-png" size "$T/resized.png")" = "320 200"

# ---- phase 2: pipeline gone, then a slow, degraded one ------------------------
stop_fake
check "the disconnected mark shows within 3.5 s" wait_stat connected "v == 0" 35
shot disconnected
check "the disconnected mark is a red border" \
    test "$("$B/rtp-gui-png" pixel "$T/disconnected.png" 1 1)" = "255 50 40"

start_fake --delay-ms 1000 --missing 1
check "connected again when the pipeline is back" wait_stat connected "v == 1" 50
xdotool key c
check "a degraded frame is marked" wait_stat degraded "v == 1" 100
shot degraded
check "the degraded mark is an orange border" \
    test "$("$B/rtp-gui-png" pixel "$T/degraded.png" 1 1)" = "255 160 0"

r0=$(stat_of redraws); t0=$(stat_of elapsed_s); f0=$(stat_of frames_shown)
for _ in 1 2 3 4 5 6; do xdotool key c; sleep 0.5; done
sleep 0.3
r1=$(stat_of redraws); t1=$(stat_of elapsed_s); f1=$(stat_of frames_shown)
rate=$(awk -v a="$r0" -v b="$r1" -v s="$t0" -v e="$t1" 'BEGIN { printf "%.1f", (b - a) / (e - s) }')
frate=$(awk -v a="$f0" -v b="$f1" -v s="$t0" -v e="$t1" 'BEGIN { printf "%.2f", (b - a) / (e - s) }')
check "the pipeline delivers at most ~1 frame/s ($frate)" awk "BEGIN { exit !($frate <= 1.5) }"
check "the GUI keeps >= 30 redraws/s meanwhile ($rate)" awk "BEGIN { exit !($rate >= 30) }"
check "frames in flight stay bounded (<= 2)" test "$(stat_of in_flight)" -le 2
n=$(stat_of degraded_retries)
check "a degraded newest full frame is asked for again, at most 3 times while the pipeline stays degraded ($n)" \
    test "${n:-0}" -ge 1 -a "${n:-9}" -le 3

# ---- quit ----------------------------------------------------------------------
xdotool key q
for _ in $(seq 30); do kill -0 $VIEW_PID 2>/dev/null || break; sleep 0.1; done
wait $VIEW_PID; rc=$?; VIEW_PID=
check "q quits with status 0" test $rc -eq 0
stop_fake

# ---- --no-lowres: full frames even while dragging; bad peers ---------------------
rm -f "$TR" "$ST"
start_fake --bad-frame 1 --error-text "shader compile failed (fake)"
"$B/rtp-viewer" $EPS -r 2 -w 200x200 --no-lowres --stats-file "$ST" \
    --trace-file "$TR" --screenshot-dir "$T/no/such/dir" \
    --eye 100,32,30 --region 8,8,8,32,32,32 \
    --iso 60,200 --opacity 1,0.4 --color d1806e,123456 >"$T/viewer3.log" 2>&1 &
VIEW_PID=$!
wait_stat frames_shown "v >= 1" 150
first=$(head -1 "$TR")
e=$(tr ' ' '\n' <<<"$first" | sed -n 's/^eye=//p')
check "--eye and --region (rtp-snap's forms) set the first FRAME_REQ (eye $e)" \
    bash -c "$(declare -f num_close); IFS=, read -r x y z <<<'$e';
        num_close \$x 100 0.01 && num_close \$y 32 0.01 && num_close \$z 30 0.01 &&
        grep -q 'center=24.00000,24.00000,24.00000 .*origin=8,8,8 size=32,32,32' <<<'$first'"
check "--iso, --opacity, --color (rtp-snap's lists) give the first FRAME_REQ's surfaces" \
    grep -q 'nsurf=2 iso=60.00000,200.00000 opacity=1.000,0.400 color=d1806e,123456 ' <<<"$first"
WID=$(xdotool search --name '^rtp-viewer$' | head -1)
xdotool windowfocus --sync "$WID" 2>/dev/null || xdotool windowfocus "$WID"
xdotool key Tab p
settle
check "p turns surface 2's colour from the command line (not in the palette) to the palette's first" \
    test "$(last_req color)" = "d1806e,e6ccb3"
xdotool mousemove --window "$WID" 100 120 mousedown 1
for x in 110 120 130 140; do xdotool mousemove --window "$WID" $x 120; sleep 0.05; done
xdotool mouseup 1
settle
n=$(grep -c 'frame=' "$TR")
check "--no-lowres: all $n FRAME_REQs of a drag are full size" \
    test "$n" -gt 2 -a -z "$(grep -v 'w=200 h=200 flags=0' "$TR")"
check "a stage's ERROR is reported, naming the stage and the text" \
    grep -q "raycaster rank 0 reported.*shader compile failed (fake)" "$T/viewer3.log"
check "a forged FRAME is dropped with a message, the viewer lives on" \
    bash -c "grep -q 'bad message on ipc://.*frames' '$T/viewer3.log' && kill -0 $VIEW_PID"
xdotool key s
sleep 0.5
check "a screenshot into a missing folder fails with a message naming it" \
    grep -q "screenshot $T/no/such/dir/rtp-viewer-0000.png.tmp" "$T/viewer3.log"
check "and the viewer keeps running" kill -0 $VIEW_PID
kill $VIEW_PID; wait $VIEW_PID; rc=$?; VIEW_PID=
check "SIGTERM ends the viewer cleanly (status $rc)" test $rc -eq 0
stop_fake
if grep -q -i 'sanitizer\|runtime error' "$T/viewer.log"; then
    fail "no sanitizer reports"; cat "$T/viewer.log"
fi
