#!/usr/bin/env bash
# tests/bench/soak.sh (make bench, not make check): issue 13's soak. A run
# under the launcher at 512^2 with -r 3 (256x256x128 u16 head, screen space,
# LP_NUM_THREADS=1) where raycaster rank 0 is SIGKILLed every 20 s and rank 1
# SIGSTOPped for 3 s every 45 s. Reports frames written, degraded frames per
# fault, and per fault when the launcher saw the death, when the driver took
# the rank out of the table, the first complete frame after that (in ms and
# frame times; target: 2 frame times after the reassignment), when the rank
# was back in the table and when frames stayed complete, then restarts, the RSS of every stage at start and end
# (target: growth <= 5 %), and what was left behind (processes, the run
# folder with its sockets, /dev/shm/rtpara-*). A launcher that ends the run
# when a raycaster dies (no supervision) is reported as such.
# Env: RTP_SOAK_S (default 600), RTP_SOAK_KILL_S (20), RTP_SOAK_STOP_S (45),
# RTP_SOAK_STOP_LEN (3), RTP_SOAK_SIZE (512x512), RTP_SOAK_KEEP (a directory
# that gets the run's logs, time-stamped in microseconds, and the faults).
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
    [ -n "${RTP_SOAK_KEEP:-}" ] && mkdir -p "$RTP_SOAK_KEEP" &&
        cp "$T"/*.log "$T/faults" "$RTP_SOAK_KEEP"/ 2>/dev/null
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
echo "per fault (ms from the fault; ft: frame times):"
echo "  seen: the launcher's exit line (kill) / out: the driver takes the rank out of the table /"
echo "  complete: the first complete frame (a frame without the rank counts) / back: the rank is"
echo "  back in the table / settled: the first complete frame after the interval's last degraded one"
printf '%7s %-4s %-3s %4s %6s %6s %8s %5s %5s %-6s %6s %8s %4s\n' "t (s)" fault rk deg seen out complete ft "+ft" verdct back settled late
nf=$(wc -l <"$T/faults")
if [ "$nf" -eq 0 ]; then echo "  (no fault was injected)"; fi
i=0
: >"$T/rec"
while read -r tf kind rank _; do
    i=$((i + 1))
    tn=$(sed -n "$((i + 1))p" "$T/faults" | cut -d' ' -f1)
    [ -n "$tn" ] || tn=$t_end
    r=${rank#rc}
    # frames received in [tf, tn): degraded ones; the first complete one (a
    # complete frame sooner than one frame time after the fault was rendered
    # before it: it does not count); the first complete after the last
    # degraded; the degraded ones after the first complete (live ranks late).
    # Frames in flight at the fault arrive complete (rendered before it):
    # "complete" is the first complete frame after the first degraded one
    # (0 when none was degraded).
    read -r deg rec settled late < <(awk -v a="$tf" -v b="$tn" '$2 == "frame" && $4 == "latency" {
            t = $1 / 1000; if (t < a || t >= b) next
            if ($0 ~ /DEGRADED/) { nd++; st = ""; if (rec != "") nl++ }
            else if (nd) { if (rec == "") rec = t - a; if (st == "") st = t - a } }
        END { if (!nd) rec = st = 0
            printf "%d %s %s %d\n", nd, rec == "" ? "never" : sprintf("%.0f", rec),
            st == "" ? "never" : sprintf("%.0f", st), nl }' "$T/out.log")
    # the launcher's and the driver's lines about this rank in [tf, tn)
    read -r seen out back < <(awk -v a="$tf" -v b="$tn" -v r="$r" '{ t = $1 / 1000; if (t < a || t >= b) next }
        $0 ~ "rtpara: raycaster rank " r " .*exited" && seen == "" { seen = t - a }
        $0 ~ "driver: raycaster rank " r " out of the table" && out == "" { out = t - a }
        $0 ~ "driver: raycaster rank " r " back in the table" { back = t - a }
        END { printf "%s %s %s\n", seen == "" ? "-" : sprintf("%.0f", seen),
            out == "" ? "-" : sprintf("%.0f", out), back == "" ? "-" : sprintf("%.0f", back) }' "$T/err.log")
    nft=$(awk -v r="$rec" -v f="$ft" 'BEGIN { if (r ~ /^[0-9]+$/ && f > 0) printf "%.1f", r / f; else print "-" }')
    # the issue's target: complete again within 2 frame times after the
    # reassignment (+ft: frame times from "out" to "complete"; a fault that
    # degraded nothing meets it)
    aft=$(awk -v r="$rec" -v o="$out" -v f="$ft" 'BEGIN { if (r == "0") print "0.0"
        else if (r ~ /^[0-9]+$/ && o ~ /^[0-9]+$/ && f > 0) printf "%.1f", (r - o) / f; else print "-" }')
    printf '%7.1f %-4s %-3s %4s %6s %6s %8s %5s %5s %-6s %6s %8s %4s\n' \
        "$(awk -v a="$tf" -v b="$t0" 'BEGIN { printf "%.1f", (a - b) / 1000 }')" \
        "${kind%-none}" "$r" "$deg" "$seen" "$out" "$rec" "$nft" "$aft" \
        "$([ "$rec" = never ] && echo MISSED || bench_verdict "$aft" "<=" 2)" "$back" "$settled" "$late"
    echo "$kind $deg $seen $out $rec $nft $back $settled $late $aft" >>"$T/rec"
    [ $ended_early -eq 1 ] && [ "$i" -eq "$nf" ] && [ "$rec" = never ] &&
        echo "         (the run ended $((t_end - tf)) ms after this fault)"
done <"$T/faults"
# per kind: the medians and the worst
for k in kill stop; do
    awk -v k="$k" -v ft="${ft/-/0}" '$1 == k { n++; d[n] = $2; c[n] = ($5 ~ /^[0-9]+$/) ? $5 : 1e12
            if ($4 ~ /^[0-9]+$/) { no++; o[no] = $4 } if ($8 ~ /^[0-9]+$/) { ns++; s[ns] = $8 }
            if ($10 ~ /^[0-9.]+$/) { na++; af[na] = $10; if ($10 <= 2) nmet++ } }
        function med(a, m,   i, j, x) { for (i = 2; i <= m; i++) { x = a[i]; for (j = i - 1; j > 0 && a[j] > x; j--) a[j + 1] = a[j]; a[j + 1] = x }
            return m ? a[int((m + 1) / 2)] : "-" }
        function mx(a, m,   i, x) { x = a[1]; for (i = 2; i <= m; i++) if (a[i] > x) x = a[i]; return m ? x : "-" }
        END { if (!n) exit
            mc = med(c, n); xc = mx(c, n)
            smc = (mc >= 1e12) ? "never" : mc; sxc = (xc >= 1e12) ? "never" : xc
            fmc = (ft > 0 && mc < 1e12) ? mc / ft : 0; fxc = (ft > 0 && xc < 1e12) ? xc / ft : 0
            printf "%s (%d): degraded median %s, max %s; out of the table median %s ms; complete median %s ms (%.1f ft), max %s ms (%.1f ft);\n",
                k, n, med(d, n), mx(d, n), med(o, no), smc, fmc, sxc, fxc
            printf "    complete <= 2 ft after out: %d of %d (median %s ft); settled median %s ms\n",
                nmet, n, med(af, na), med(s, ns) }' "$T/rec"
done
echo "(late: degraded frames after the first complete one, a live rank missing its deadline on"
echo " a loaded machine; never: no complete frame before the next fault or the end)"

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

# rtp-snap's records of the frames (viewer/snap.c: struct row 16 B, a
# struct rtp_rank_time of 16 B per rank, 64 + 64 B of missing and out
# ranks, a float: 196 B at -r 3), kept for stats.tsv: the output itself
if [ -n "${rss0[viewer]:-}" ] && [ -n "${rss1[viewer]:-}" ]; then
    rec_kb=$((nfr * 196 / 1024))
    echo "  (rtp-snap holds 196 B of stats.tsv record per frame: $rec_kb kB for $nfr frames; its growth" \
        "less those: $(awk -v a="${rss0[viewer]}" -v b="${rss1[viewer]}" -v r="$rec_kb" 'BEGIN { printf "%.1f", 100 * (b - r - a) / a }') %)"
fi

echo
left=$(bench_leftovers "$rd" "$shm_glob")
echo "left behind: $left"
[ "$left" = nothing ] || exit 1
exit 0
