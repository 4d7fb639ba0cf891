# shellcheck shell=bash
# tests/bench/benchlib.sh: helpers the benches source (scaling.sh, soak.sh,
# loader.sh, meta.sh, dicom.sh): per-process CPU and RSS from /proc, the
# stages of one launcher run, the big phantoms (cached), a loader's best
# load, and met/MISSED verdicts. Not a bench itself.

BENCH_ROOT=${BENCH_ROOT:-$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)}
BENCH_BIN=${RTP_BIN:-$BENCH_ROOT/bin}
export RTP_BIN=$BENCH_BIN
BENCH_TCK=$(getconf CLK_TCK)
# Generated volumes are kept between runs (512^3 u16 takes ~20 s of CPU,
# 1024^3 ~3 min); RTP_BENCH_CACHE moves them, removing the folder frees 2.3 GiB.
BENCH_CACHE=${RTP_BENCH_CACHE:-/tmp/rtp-bench-cache-$(id -u)}

bench_need() { # prog...: exit 1 naming the first one missing
    local p
    for p in "$@"; do
        [ -x "$BENCH_BIN/$p" ] || { echo "bench: $BENCH_BIN/$p missing (make first)" >&2; exit 1; }
    done
}

bench_now_ms() { local t=${EPOCHREALTIME/./}; echo $((t / 1000)); }

# bench_cpu PID: sets REPLY to the user + system CPU of PID so far, ms
# (utime and stime, fields 14 and 15 of /proc/PID/stat), empty when PID is
# gone; no fork, so a monitor can call it every 20 ms.
bench_cpu() {
    local s
    REPLY=
    { read -r s <"/proc/$1/stat"; } 2>/dev/null || return 0
    s=${s##*) } # after "pid (comm) "
    # shellcheck disable=SC2086
    set -- $s
    REPLY=$(((${12} + ${13}) * 1000 / BENCH_TCK))
}

# bench_sleep SECONDS: sleep without a fork (read -t on a pipe nobody writes).
exec {BENCH_SLEEP_FD}<> <(:)
bench_sleep() { read -r -t "$1" -u "$BENCH_SLEEP_FD" _ 2>/dev/null || :; }

# bench_load PATH TMPDIR: `rtp-loader --load-only PATH`, best of 3 warm
# runs: BENCH_LOAD_NS (the best run's whole-process time), BENCH_LOAD_MS
# (that run's load_ms line) and BENCH_LOAD_RSS_KB (the largest peak RSS of
# the three). A failed run returns 1 with BENCH_LOAD_ERR saying why.
bench_load() {
    local path=$1 tmp=$2 i t0 t1 out rc r
    BENCH_LOAD_NS=999999999999 BENCH_LOAD_MS='' BENCH_LOAD_RSS_KB=0 BENCH_LOAD_ERR=''
    for i in 1 2 3; do
        t0=$(date +%s%N)
        out=$(/usr/bin/time -f 'maxrss_kb %M' -o "$tmp/time.out" "$BENCH_BIN/rtp-loader" \
            --load-only --session "bench$$-$i" "$path" 2>"$tmp/time.err")
        rc=$?
        t1=$(date +%s%N)
        if [ $rc -ne 0 ]; then
            BENCH_LOAD_ERR="rc $rc: $(tail -1 "$tmp/time.err")"
            return 1
        fi
        if ((t1 - t0 < BENCH_LOAD_NS)); then
            BENCH_LOAD_NS=$((t1 - t0))
            BENCH_LOAD_MS=$(sed -n 's/^load_ms: //p' <<<"$out")
        fi
        r=$(sed -n 's/^maxrss_kb //p' "$tmp/time.out")
        ((r > BENCH_LOAD_RSS_KB)) && BENCH_LOAD_RSS_KB=$r
    done
    return 0
}

# bench_rss_kb PID: VmRSS in kB; empty when PID is gone.
bench_rss_kb() { awk '/^VmRSS:/ {print $2}' "/proc/$1/status" 2>/dev/null; }

# bench_stages RUNDIR: "NAME PID" for every live process whose command line
# names RUNDIR (the stages of that launcher run, under restarts too): NAME
# is loader, compositor, viewer or rcK (raycaster rank K).
bench_stages() {
    local p cmd name
    for p in $(pgrep -f -- "$1/" 2>/dev/null); do
        cmd=$(tr '\0' ' ' <"/proc/$p/cmdline" 2>/dev/null) || continue
        case $cmd in
        *rtp-raycaster*--rank\ *) name=rc$(sed -n 's/.*--rank \([0-9]*\).*/\1/p' <<<"$cmd") ;;
        *rtp-loader*) name=loader ;;
        *rtp-compositor*) name=compositor ;;
        *rtp-snap* | *rtp-viewer*) name=viewer ;;
        *) continue ;;
        esac
        case $cmd in setpriv*) continue ;; esac
        echo "$name $p"
    done
}

# bench_phantom N: prints the path of the cached N^3 u16 head phantom (.nrrd,
# raw), writing it first when missing.
bench_phantom() {
    local n=$1 f=$BENCH_CACHE/head$1.nrrd
    mkdir -p "$BENCH_CACHE" || return 1
    if [ ! -s "$f" ]; then
        local t0
        t0=$(bench_now_ms)
        "$BENCH_BIN/rtp-phantom" --kind head --sizes "${n}x${n}x${n}" --out "$f" --quiet >&2 || return 1
        echo "# wrote $f in $(( $(bench_now_ms) - t0 )) ms" >&2
    fi
    echo "$f"
}

# bench_verdict VALUE OP TARGET: "met" or "MISSED" (OP is >= or <=); "-"
# when VALUE is not a number.
bench_verdict() {
    awk -v v="$1" -v op="$2" -v t="$3" 'BEGIN {
        if (v !~ /^[-+]?[0-9]*\.?[0-9]+([eE][-+]?[0-9]+)?$/) { print "-"; exit }
        ok = op == ">=" ? v + 0 >= t + 0 : v + 0 <= t + 0
        print ok ? "met" : "MISSED" }'
}

# bench_leftovers RUNDIR SESSION_GLOB: what a finished run left: processes
# naming RUNDIR, the folder itself, /dev/shm segments matching the glob.
bench_leftovers() {
    local left=""
    [ -n "$(pgrep -f -- "$1/" 2>/dev/null)" ] && left+=" processes:$(pgrep -f -- "$1/" | tr '\n' ' ')"
    [ -e "$1" ] && left+=" $1"
    # shellcheck disable=SC2086
    for s in /dev/shm/$2; do [ -e "$s" ] && left+=" $s"; done
    echo "${left:-nothing}"
}
