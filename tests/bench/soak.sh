#!/usr/bin/env bash
# tests/bench/soak.sh (make bench, not make check): issue 13's soak. A run
# under the launcher at 512^2 with -r 3 (256x256x128 u16 head, screen space,
# LP_NUM_THREADS=1) where raycaster rank 0 is SIGKILLed every 20 s and rank 1
# SIGSTOPped for 3 s every 45 s. Reports frames written, degraded frames per
# fault, the time until frames are complete again after each fault (in ms
# and in frame times), restarts, the RSS of every stage at start and end
# (target: growth <= 5 %), and what was left behind (processes, the run
# folder with its sockets, /dev/shm/rtpara-*). A launcher that ends the run
# when a raycaster dies (no supervision) is reported as such.
# Env: RTP_SOAK_S (default 600), RTP_SOAK_KILL_S (20), RTP_SOAK_STOP_S (45),
# RTP_SOAK_STOP_LEN (3), RTP_SOAK_SIZE (512x512).
set -u
# shellcheck source=tests/bench/benchlib.sh
. "$(dirname "${BASH_SOURCE[0]}")/benchlib.sh"
root=$BENCH_ROOT bin=$BENCH_BIN
bench_need rtp-loader rtp-raycaster rtp-compositor rtp-snap rtp-phantom
dur=${RTP_SOAK_S:-600} kill_s=${RTP_SOAK_KILL_S:-20} stop_s=${RTP_SOAK_STOP_S:-45}
stop_len=${RTP_SOAK_STOP_LEN:-3} size=${RTP_SOAK_SIZE:-512x512}
uid=$(id -u)
T=$(mktemp -d /tmp/rtp-bench-soak.XXXXXX)
rd=$T/run lp=
cleanup() {
    [ -n "$lp" ] && kill -TERM "$lp" 2>/dev/null && wait "$lp" 2>/dev/null
    # a stage left stopped would never see TERM
    for p in $(pgrep -f -- "$rd/" 2>/dev/null); do kill -CONT "$p" 2>/dev/null; done
    rm -rf "$T"
}
trap cleanup EXIT
trap 'exit 130' INT TERM
echo "# soak: ${dur} s at $size, -r 3; SIGKILL of raycaster rank 0 every ${kill_s} s, SIGSTOP of" \
    "rank 1 for ${stop_len} s every ${stop_s} s; $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg)"
"$bin/rtp-phantom" --kind head --out "$T/head.nrrd" --quiet || exit 1

stamp() { local l; while IFS= read -r l; do echo "${EPOCHREALTIME/./} $l"; done; }
t_launch=$(bench_now_ms)
LP_NUM_THREADS=1 "$root/scripts/rtpara" -r 3 -q false -i "$T/head.nrrd" -w "$size" --run-dir "$rd" \
    -a --out "$T/out" --no-images --frames 100000 -v --timeout-ms 120000 \
    > >(stamp >"$T/out.log") 2> >(stamp >"$T/err.log") &
lp=$!
shm_glob="rtpara-$uid-run-$lp*"

# the first frame
while kill -0 "$lp" 2>/dev/null && ! grep -q ' frame 0 ' "$T/out.log" 2>/dev/null; do bench_sleep 0.1; done
if ! kill -0 "$lp" 2>/dev/null; then
    echo "soak: the run ended before its first frame:"; tail -5 "$T/err.log" | cut -d' ' -f2-
    exit 1
fi
t0=$(bench_now_ms)
echo "first frame $((t0 - t_launch)) ms after the launcher started"
declare -A rss0 rss1 pids_seen pid_now
sample() { # RSS and PIDs of every stage now
    local nm p
    while read -r nm p; do
        pid_now[$nm]=$p
        [[ " ${pids_seen[$nm]:-} " == *" $p "* ]] || pids_seen[$nm]+=" $p"
        bench_rss_kb_v "$p"
        [ -n "$REPLY" ] || continue
        [ -n "${rss0[$nm]:-}" ] || rss0[$nm]=$REPLY
        rss1[$nm]=$REPLY
    done < <(bench_stages "$rd")
}
bench_rss_kb_v() { local k v _; REPLY=; while read -r k v _; do [ "$k" = VmRSS: ] && { REPLY=$v; return; }; done 2>/dev/null <"/proc/$1/status"; }
# the start RSS after 5 s of frames (buffers sized, caches warm), before
# the first fault at RTP_SOAK_KILL_S
bench_sleep $((kill_s < 10 ? kill_s / 2 : 5))
sample

# ---- faults -----------------------------------------------------------------
: >"$T/faults"
next_kill=$((t0 + kill_s * 1000)) next_stop=$((t0 + stop_s * 1000)) end=$((t0 + dur * 1000))
stopped="" cont_at=0 last_sample=0 ended_early=0
while :; do
    now=$(bench_now_ms)
    if ! kill -0 "$lp" 2>/dev/null; then ended_early=1; break; fi
    [ "$now" -ge "$end" ] && break
    if [ -n "$stopped" ] && [ "$now" -ge "$cont_at" ]; then
        kill -CONT "$stopped" 2>/dev/null; stopped=
    fi
    if [ "$now" -ge "$next_kill" ]; then
        sample
        p=${pid_now[rc0]:-}
        if [ -n "$p" ] && kill -KILL "$p" 2>/dev/null; then
            echo "$now kill rc0 $p" >>"$T/faults"
        else
            echo "$now kill-none rc0 -" >>"$T/faults"
        fi
        next_kill=$((next_kill + kill_s * 1000))
    fi
    if [ "$now" -ge "$next_stop" ] && [ -z "$stopped" ]; then
        sample
        p=${pid_now[rc1]:-}
        if [ -n "$p" ] && kill -STOP "$p" 2>/dev/null; then
            stopped=$p cont_at=$((now + stop_len * 1000))
            echo "$now stop rc1 $p" >>"$T/faults"
        fi
        next_stop=$((next_stop + stop_s * 1000))
    fi
    if [ $((now - last_sample)) -ge 5000 ]; then sample; last_sample=$now; fi
    bench_sleep 0.1
done
[ -n "$stopped" ] && kill -CONT "$stopped" 2>/dev/null
t_end=$(bench_now_ms)
[ $ended_early -eq 0 ] && sample
# stop the run as a user would (^C): rtp-snap writes stats.tsv on the way out
kill -INT "$lp" 2>/dev/null
for _ in $(seq 100); do kill -0 "$lp" 2>/dev/null || break; bench_sleep 0.1; done
kill -0 "$lp" 2>/dev/null && { echo "soak: the launcher ignored SIGINT for 10 s; killing it"; kill -KILL "$lp"; }
wait "$lp"
lst=$?
lp=
bench_sleep 0.5 # the watchdog and the stamps finish

# ---- report -------------------------------------------------------------------
echo
if [ $ended_early -eq 1 ]; then
    echo "RUN ENDED EARLY after $(( (t_end - t0) / 1000 )) s of ${dur} s (launcher status $lst):"
    grep -E 'exited|stopping|error|ERROR' "$T/err.log" | head -3 | cut -d' ' -f2- | sed 's/^/  /'
    echo "  (without supervision a killed raycaster ends the run; issue 13 item 1 fixes that)"
else
    echo "ran ${dur} s with faults; launcher status $lst after SIGINT"
fi
nfr=$(grep -c ' frame [0-9]* latency' "$T/out.log")
ndeg=$(grep -c ' frame [0-9]* latency.*DEGRADED' "$T/out.log")
echo "frames written: $nfr ($ndeg degraded)"
# median frame interval before the first fault: the frame time
awk -v f0="$(head -1 "$T/faults" | cut -d' ' -f1)" '$2 == "frame" && $4 == "latency" {
        t = $1 / 1000; if (f0 != "" && t >= f0 + 0) exit; if (p) d[++n] = t - p; p = t }
    END { if (!n) { print "-"; exit }
        for (i = 2; i <= n; i++) { x = d[i]; for (j = i - 1; j > 0 && d[j] > x; j--) d[j + 1] = d[j]; d[j + 1] = x }
        printf "%.1f\n", d[int((n + 1) / 2)] }' "$T/out.log" >"$T/ft"
ft=$(cat "$T/ft")
echo "frame time before the first fault (median interval): $ft ms"
echo
echo "per fault: degraded frames until the next fault, time until frames are complete again"
printf '%8s %-5s %-4s %8s %12s %12s %-8s %-6s\n' "t (s)" fault rank degraded "complete ms" "frame times" target verdict
nf=$(wc -l <"$T/faults")
if [ "$nf" -eq 0 ]; then echo "  (no fault was injected)"; fi
i=0
while read -r tf kind rank _; do
    i=$((i + 1))
    tn=$(sed -n "$((i + 1))p" "$T/faults" | cut -d' ' -f1)
    [ -n "$tn" ] || tn=$t_end
    # frames received in [tf, tn): degraded ones, and the first complete frame
    # after the last degraded one (or after tf if none was degraded)
    # (a complete frame sooner than one frame time after the fault was
    # rendered before it: it does not count)
    read -r deg rec < <(awk -v a="$tf" -v b="$tn" -v ft="${ft/-/0}" '$2 == "frame" && $4 == "latency" {
            t = $1 / 1000; if (t < a || t >= b) next
            if ($0 ~ /DEGRADED/) { nd++; rec = ""; last = t }
            else if (rec == "" && t - a >= ft) rec = t - a }
        END { printf "%d %s\n", nd, rec == "" ? "never" : sprintf("%.0f", rec) }' "$T/out.log")
    nft=$(awk -v r="$rec" -v f="$ft" 'BEGIN { if (r ~ /^[0-9]+$/ && f > 0) printf "%.1f", r / f; else print "-" }')
    # target: complete again within 2 frame times after the reassignment, which
    # itself waits two missed deadlines: reported against 4 frame times
    printf '%8.1f %-5s %-4s %8s %12s %12s %-8s %-6s\n' "$(awk -v a="$tf" -v b="$t0" 'BEGIN { printf "%.1f", (a - b) / 1000 }')" \
        "${kind%-none}" "$rank" "$deg" "$rec" "$nft" "<=4 ft" \
        "$([ "$rec" = never ] && echo MISSED || bench_verdict "$nft" "<=" 4)"
    [ $ended_early -eq 1 ] && [ "$i" -eq "$nf" ] && [ "$rec" = never ] &&
        echo "         (the run ended $((t_end - tf)) ms after this fault)"
done <"$T/faults"
echo "(complete ms: from the fault to the first complete frame after its degraded ones; 'never':"
echo " no complete frame before the next fault or the end; target: 2 frame times after the"
echo " reassignment, which follows two missed deadlines, so <= 4 frame times from the fault)"

echo
echo "restarts (distinct PIDs per stage - 1; the launcher's own lines below):"
for nm in $(printf '%s\n' "${!pids_seen[@]}" | sort); do
    set -- ${pids_seen[$nm]}
    printf '  %-10s %d\n' "$nm" $(($# - 1))
done
grep -i 'restart' "$T/err.log" | cut -d' ' -f2- | head -5 | sed 's/^/  launcher: /'

echo
echo "RSS of every stage, start and end (kB; a restarted stage's end is its newest process):"
printf '  %-10s %9s %9s %8s %-7s %-6s\n' stage start end growth target verdict
for nm in $(printf '%s\n' "${!rss0[@]}" | sort); do
    a=${rss0[$nm]} b=${rss1[$nm]:-}
    g=$(awk -v a="$a" -v b="$b" 'BEGIN { if (a > 0 && b != "") printf "%.1f", 100 * (b - a) / a; else print "-" }')
    printf '  %-10s %9s %9s %7s%% %-7s %-6s\n' "$nm" "$a" "${b:--}" "$g" "<=5%" "$(bench_verdict "$g" "<=" 5)"
done

echo
left=$(bench_leftovers "$rd" "$shm_glob")
echo "left behind: $left"
[ "$left" = nothing ] || exit 1
exit 0
