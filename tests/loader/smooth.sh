#!/usr/bin/env bash
# tests/loader/smooth.sh: --smooth SIGMA end to end. rtp-loader's flag
# errors and its load line; then scripts/rtpara --smooth renders the head
# phantom with 3-unit slices (1,1,3 spacing, a slice staircase) through
# rtp-snap in curvature-raw, and the noise of the mean curvature (k1+k2)/2
# over a nearly flat patch of the skin drops as SIGMA grows (0, 1.5, 3).
set -u
# shellcheck source=tests/lib/tap.sh
. "$(dirname "$0")/../lib/tap.sh"
ROOT=${RTP_ROOT:-$(cd "$(dirname "$0")/../.." && pwd)}
BIN=${RTP_BIN:-$ROOT/bin}
T=$RTP_TMP/loader-smooth.$$; mkdir -p "$T"
trap 'rm -rf "$T"' EXIT

"$BIN/rtp-phantom" --kind head --sizes 128x128x48 --spacing 1,1,3 --out "$T/head.nrrd" --quiet
check "phantom head 128x128x48, spacing 1,1,3" test -s "$T/head.nrrd"

# --- the loader's flag ----------------------------------------------------
for bad in -1 nan inf x 1e999; do
    out=$("$BIN/rtp-loader" --load-only --smooth "$bad" "$T/head.nrrd" 2>&1); st=$?
    [ $st -eq 2 ] && [[ $out == *"--smooth '$bad': want SIGMA >= 0"* ]]
    ok $? "rtp-loader --smooth $bad: exit $st, '$out'"
done
out=$("$BIN/rtp-loader" --load-only --smooth 145 "$T/head.nrrd" 2>&1); st=$?
[ $st -eq 2 ] && [[ $out == *"--smooth 145: want 0 (off) up to the volume's largest extent 144"* ]]
ok $? "--smooth beyond the extent (128,128,144): exit $st, '$out'"
out=$("$BIN/rtp-loader" --load-only --smooth 2 --smooth-threads 0 "$T/head.nrrd" 2>&1); st=$?
[ $st -eq 2 ] && [[ $out == *"--smooth-threads '0': want 1..64"* ]]
ok $? "--smooth-threads 0: exit $st"
out=$("$BIN/rtp-loader" --load-only --smooth 2 --smooth-threads 3 "$T/head.nrrd" 2>&1); st=$?
[ $st -eq 0 ] && [[ $out == *"u16 -> u8 in "*"; smoothed sigma 2 = 2,2,0.667 voxels in "*" ms, 3 threads)"* ]] &&
    [[ $out == *"smooth_ms: "* ]]
ok $? "the load line has the smoothing and its time: $(echo "$out" | grep smoothed)"
out=$("$BIN/rtp-loader" --load-only --smooth 0 "$T/head.nrrd" 2>&1); st=$?
[ $st -eq 0 ] && [[ $out != *smoothed* && $out != *smooth_ms* ]]; ok $? "--smooth 0: off, nothing said"

# --- under the launcher: noise of the mean curvature against SIGMA ---------
if ! command -v python3 >/dev/null; then
    skip "python3 not found: cannot read the curvature PFM"
    exit $((tap_failed > 0))
fi
# std of channel 3 ((k1+k2)/2) over the pixels hit in the central 32x32
# of a 128x128 PFM (bottom-to-top rows: the patch is symmetric)
std() {
    python3 - "$1" <<'PY'
import array, math, sys
f = open(sys.argv[1], 'rb')
assert f.readline().strip() == b'PF'
w, h = map(int, f.readline().split())
scale = float(f.readline())
a = array.array('f')
a.frombytes(f.read(w * h * 12))
if scale > 0:
    a.byteswap()
v = [a[(y * w + x) * 3 + 2] for y in range(h // 2 - 16, h // 2 + 16)
     for x in range(w // 2 - 16, w // 2 + 16) if math.isfinite(a[(y * w + x) * 3 + 2])]
m = sum(v) / len(v)
print("%d %.6f %.6f" % (len(v), m, math.sqrt(sum((x - m) ** 2 for x in v) / len(v))))
PY
}
# run NAME SIGMA [where]: where=app puts --smooth among the viewer's flags
run() {
    local name=$1 s=$2 where=${3:-}
    local pre=(--smooth "$s") post=()
    [ "$where" = app ] && { pre=(); post=(--smooth "$s"); }
    mkdir -p "$T/$name"
    (cd "$T/$name" && exec timeout 60 "$ROOT/scripts/rtpara" -r 1 -q false -i "$T/head.nrrd" \
        -s 128x128x48 -w 128x128 --viewer rtp-snap "${pre[@]+"${pre[@]}"}" -a \
        "${post[@]+"${post[@]}"}" --shade curvature-raw --iso 550 --eye 220,64,220 --out ./o \
        >"$T/$name/out.log" 2>&1)
}
declare -A sd
for s in 0 1.5 3; do
    where=; [ "$s" = 3 ] && where=app
    run "s$s" "$s" $where; rc=$?
    log=$T/s$s/out.log
    line=$(grep -m1 '^rtp-loader: .* in /rtpara' "$log")
    if [ "$s" = 0 ]; then
        [ $rc -eq 0 ] && [[ $line == *"u16 -> u16 in "* ]] && [[ $line != *smoothed* ]]
    else
        [ $rc -eq 0 ] && [[ $line == *"u16 -> f32 in "*"; smoothed sigma $s = "*" voxels in "*" ms, "* ]]
    fi
    ok $? "rtpara --smooth $s${where:+ (after -a)}: exit $rc; $line" || sed 's/^/# /' "$log" | tail -5
    read -r n mean sd[$s] < <(std "$T/s$s/o/frame-0000-curv.pfm" 2>/dev/null) || sd[$s]=
    echo "# --smooth $s: mean curvature over $n pixels: mean $mean, std ${sd[$s]}"
done
awk -v a="${sd[0]}" -v b="${sd[1.5]}" -v c="${sd[3]}" \
    'BEGIN { exit !(a != "" && b != "" && c != "" && b < 0.5 * a && c < 0.7 * b) }'
ok $? "curvature noise drops with SIGMA: std ${sd[0]} (0) > ${sd[1.5]} (1.5) > ${sd[3]} (3)"
# a process substitution (std above) may still be exiting: give it 3 s
for _ in $(seq 30); do
    procs=$(pgrep -f -- "$T/" | grep -vx "$$" || true)
    [ -z "$procs" ] && break
    sleep 0.1
done
[ -z "$procs" ]; ok $? "no process left (${procs:-none}${procs:+: $(ps -o args= -p "${procs%%$'\n'*}" 2>/dev/null)})"
exit $((tap_failed > 0))
