#!/usr/bin/env bash
# tests/pipeline/accounting.sh: the per-rank accounting of FRAMELETs
# (cpu_ms, pixels; docs/PROTOCOL.md) as rtp-snap's stats.tsv shows it. Two
# rtp-raycasters started by hand on a 64^3 head phantom: over a 40-frame
# orbit the cpu_ms of each rank sums to no more than the process's own CPU
# (/proc/PID/stat utime + stime, read before it exits) and to at least a
# fraction of it (the rest is startup, the brick upload and the idle loop);
# a view that puts the head in the left tile gives rank 0 pixels > 0 and
# rank 1 (an empty tile) pixels 0.
set -u
. "$(dirname "$0")/lib.sh"
for p in rtp-loader rtp-raycaster rtp-compositor rtp-snap rtp-phantom; do
    if [ ! -x "$BIN/$p" ]; then
        skip "accounting: $p not built"
        exit 0
    fi
done
T=$TMPB/accounting.$$
mkdir -p "$T/run"
chmod 700 "$T/run"
ep() { echo "ipc://$T/run/$1"; }
# CPU of a live process in ms from /proc/PID/stat (fields 14, 15: utime,
# stime in clock ticks; the command name may hold spaces: cut after ')')
proc_cpu_ms() {
    local tck
    tck=$(getconf CLK_TCK)
    sed 's/^.*) //' "/proc/$1/stat" | awk -v t="$tck" '{ printf "%.0f", ($12 + $13) * 1000 / t }'
}
# the sum of column NAME of stats.tsv
col_sum() { # file name
    awk -F'\t' -v c="$2" 'NR == 1 { for (i = 1; i <= NF; i++) if ($i == c) k = i; next }
        k && $k != "-" { s += $k } END { if (!k) exit 1; printf "%.1f", s }' "$1"
}

pids=()
cleanup() {
    local p
    for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null; done
    for p in "${pids[@]}"; do wait "$p" 2>/dev/null; done
}
trap cleanup EXIT
"$BIN/rtp-phantom" --kind head --sizes 64x64x64 --out "$T/head.nrrd" --quiet
"$BIN/rtp-loader" --session "acct$$" --bind "$(ep loader)" --ctl "$(ep ctl)" "$T/head.nrrd" \
    2>"$T/loader.log" &
loader=$!
pids=($loader)
# the compositor and 2 raycasters: they say HELLO once, so each rtp-snap
# gets its own (the loader answers any)
stages=()
start_stages() {
    "$BIN/rtp-compositor" --framereq "$(ep pub)" --bind "$(ep framelet)" \
        --frame "$(ep frames)" --ctl "$(ep ctl)" 2>>"$T/comp.log" &
    stages=($!)
    for r in 0 1; do
        LP_NUM_THREADS=1 "$BIN/rtp-raycaster" --rank $r --loader "$(ep loader)" \
            --framereq "$(ep pub)" --framelet "$(ep framelet)" --ctl "$(ep ctl)" 2>>"$T/rc.log" &
        stages+=($!)
    done
    pids=($loader "${stages[@]}")
}
stop_stages() {
    local p
    for p in "${stages[@]}"; do kill -TERM "$p" 2>/dev/null; done
    for p in "${stages[@]}"; do wait "$p" 2>/dev/null; done
    pids=($loader)
}
snap() { # out [args]
    local out=$1
    shift
    "$BIN/rtp-snap" --pub "$(ep pub)" --frame-ep "$(ep frames)" --ctl "$(ep ctl)" \
        --loader "$(ep loader)" --raycasters 2 --out "$T/$out" \
        --timeout-ms 30000 "$@" >"$T/$out.log" 2>&1
}
# hits (finite depths) in the left and right half of a 128-wide PFM
pfm_halves() {
    local hdr
    hdr=$(head -c 64 "$1" | head -3 | wc -c) # "Pf\n128 128\n-1.0\n"
    tail -c +$((hdr + 1)) "$1" | od -An -v -tf4 -w512 |
        awk '{ for (i = 1; i <= NF; i++) if ($i !~ /inf/) { if (i <= 64) l++; else r++ } }
            END { printf "%d %d", l, r }'
}

# --- cpu_ms against /proc ----------------------------------------------------
start_stages
snap orbit --size 256x256 --frames 40 --no-images
st=$?
ok $st "accounting: rtp-snap ran a 40-frame orbit with 2 raycasters (exit $st: $(tail -1 "$T/orbit.log"))"
grep -q -E 'busiest rank [01]: [0-9]+ % of CPU' "$T/orbit.log"
ok $? "accounting: the summary names the busiest rank's share: $(grep -o 'busiest rank [^;]*' "$T/orbit.log")"
head -1 "$T/orbit/stats.tsv" | grep -q -P '\trender_ms_0\tcpu_ms_0\tpixels_0\trender_ms_1\tcpu_ms_1\tpixels_1\tout\tmissing$'
ok $? "accounting: stats.tsv has cpu_ms_R and pixels_R after each render_ms_R"
for r in 0 1; do
    pid=${stages[$((r + 1))]}
    if [ ! -r "/proc/$pid/stat" ]; then
        fail "accounting: raycaster $r (pid $pid) is gone before its CPU could be read"
        continue
    fi
    proc=$(proc_cpu_ms "$pid")
    sum=$(col_sum "$T/orbit/stats.tsv" "cpu_ms_$r")
    wall=$(col_sum "$T/orbit/stats.tsv" "render_ms_$r")
    frac=$(awk -v s="$sum" -v p="$proc" 'BEGIN { printf "%.2f", (p > 0 ? s / p : 0) }')
    # /proc counts in clock ticks: allow one tick per thread of rounding
    # (Mesa's and libzmq's threads); cpu_ms is exact (CLOCK_PROCESS_CPUTIME_ID)
    awk -v s="$sum" -v p="$proc" 'BEGIN { exit !(s <= p + 50) }'
    ok $? "accounting: rank $r: cpu_ms sums to $sum ms <= the process's $proc ms (/proc/$pid/stat; render_ms sums to $wall)"
    # measured 0.77 to 0.79 over 40 frames (2 cores shared by the whole
    # pipeline): the rest, about 110 ms, is startup (context, first
    # shaders), the brick upload and the idle loop. Over 12 frames it read
    # 0.44 to 0.74, the frames' ~10 ms each hardly more than the startup.
    awk -v f="$frac" 'BEGIN { exit !(f >= 0.6) }'
    ok $? "accounting: rank $r: the framelets account for $frac of the process's CPU (at least 0.6)"
done

# --- pixels: the head in the left tile, nothing in the right one ------------
# eye and centre 60 voxels to the right of the head's middle (32,32,32),
# looking along +y: the head spans ndc x from below -1 to about -0.3; the
# equal halves (--balance off: the balanced first frame is sized from the
# region's footprint, which would hand the right tile part of the box)
stop_stages
start_stages
snap empty --size 128x128 --frames 1 --eye 92,-150,32 --center 92,32,32 --balance off
st=$?
ok $st "accounting: rtp-snap rendered the off-centre view (exit $st)"
p0=$(col_sum "$T/empty/stats.tsv" pixels_0)
p1=$(col_sum "$T/empty/stats.tsv" pixels_1)
awk -v a="$p0" -v b="$p1" 'BEGIN { exit !(a > 0 && b == 0) }'
ok $? "accounting: rank 0's tile (the head) marched $p0 pixels, rank 1's empty tile $p1"
read -r hl hr <<<"$(pfm_halves "$T/empty/frame-0000.pfm")"
[ "${hl:-0}" -gt 0 ] && [ "${hr:-1}" -eq 0 ]
ok $? "accounting: the image has $hl surface pixels in rank 0's tile, ${hr:-?} in rank 1's"
pixels_orbit=$(col_sum "$T/orbit/stats.tsv" pixels_0)
awk -v a="$pixels_orbit" 'BEGIN { exit !(a > 0) }'
ok $? "accounting: the orbit's rank 0 marched $pixels_orbit pixels in all"

cleanup
trap - EXIT
segs=$(ls /dev/shm | grep -c "^rtpara-$(id -u)-acct$$\$")
[ "$segs" -eq 0 ]; ok $? "accounting: the loader's segment is gone"
left=$(procs_with "$T/run")
[ -z "$left" ]; ok $? "accounting: no stage left running (${left:-none})"
[ -n "${KEEP:-}" ] || rm -rf "$T"
exit $((tap_failed > 0))
