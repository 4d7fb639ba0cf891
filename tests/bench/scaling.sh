#!/usr/bin/env bash
# tests/bench/scaling.sh (make bench): does adding a raycaster divide the
# work? Issue 12's table: modeled speedup S(N), total work W(N), real wall
# fps of -r 2 against -r 1, pipeline overhead, and the 512^3 u16 volume
# (first image, fps, each rank's texture), each row against its target.
#
# CPU per frame comes from two places, both printed: the raycasters' own
# counters in /proc/PID/stat (sampled when the first frame is back and when
# the run ends; frame 0 uploads the bricks and is left out), and rtp-snap's
# stats.tsv cpu_ms_<rank> columns when the binaries write them ("-" if not).
# S(N) = mean CPU/frame of 1 rank / mean over frames of the busiest rank's
# CPU/frame (from /proc: the busiest rank's mean, a lower bound of that
# mean of maxima); W(N) = all ranks' CPU / 1 rank's. The verdict uses
# stats.tsv where present, else /proc.
#
# Env: BENCH_QUICK=1 (N = 1, 4; 8 frames; 512^2 head and the MRI brain;
# ~4 min) or the full run (N = 1, 2, 4, 8; 16 frames; ~15 min on 2 cores);
# BENCH_FRAMES, BENCH_NS ("1 2 4 8") override; BENCH_BIG=0 skips 512^3;
# BENCH_DECOMP=screen (or object) runs only that decomposition's rows;
# BENCH_FROM (1) is the first frame of stats.tsv counted (3: after the
# balance has seen a frame back); BENCH_STILL_FRAMES (360; 0 skips, as
# BENCH_QUICK does) is the length of the near-still orbit of N = 1, 4, 8.
set -u
# shellcheck source=tests/bench/benchlib.sh
. "$(dirname "${BASH_SOURCE[0]}")/benchlib.sh"
root=$BENCH_ROOT bin=$BENCH_BIN
bench_need rtp-loader rtp-raycaster rtp-compositor rtp-snap rtp-phantom
quick=${BENCH_QUICK:-}
if [ -n "$quick" ]; then
    frames=${BENCH_FRAMES:-8} ns=${BENCH_NS:-"1 4"}
else
    frames=${BENCH_FRAMES:-16} ns=${BENCH_NS:-"1 2 4 8"}
fi
decomps=${BENCH_DECOMP:-"screen object"}
T=$(mktemp -d /tmp/rtp-bench-scaling.XXXXXX)
launchers=()
cleanup() {
    local p
    for p in "${launchers[@]}"; do kill -TERM "$p" 2>/dev/null && wait "$p" 2>/dev/null; done
    rm -rf "$T"
}
trap cleanup EXIT
trap 'exit 130' INT TERM
echo "# scaling bench: $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg) (shared);" \
    "${quick:+quick mode, }$frames-frame orbits, N in {${ns// /,}}"

# A fixed, long compositor deadline: the bench measures how the work
# divides. With the adaptive one, a rank that other work on these shared
# cores keeps from a core misses two deadlines, leaves the table, and every
# rank then uploads a new brick: the MRI brain's W(4) object read 3.2 (/proc)
# and 4.1 (stats.tsv) with 5 reassignments in 8 frames, and the two sources
# disagreed because stats.tsv has no cpu_ms for the frames a rank missed.
# BENCH_DEADLINE_MS=0 keeps the adaptive deadline.
deadline=${BENCH_DEADLINE_MS:-60000}
balance_ok=0
"$bin/rtp-snap" --help 2>&1 | grep -q -- '--balance' && balance_ok=1
[ $balance_ok -eq 0 ] && echo "# rtp-snap has no --balance: screen space runs as it is (equal tiles today)"

# run NAME THREADS VOLUME QUANT DECOMP N SIZE FRAMES [rtp-snap args...]:
# one launcher run, LP_NUM_THREADS=THREADS per raycaster; writes
# $T/NAME.res (key=value) and keeps $T/NAME.log and $T/NAME/stats.tsv.
run() {
    local name=$1 thr=$2 vol=$3 q=$4 dc=$5 n=$6 sz=$7 nf=$8
    shift 8
    local log=$T/$name.log rd=$T/rd-$name out=$T/$name res=$T/$name.res
    local t0 t_first="" t_full="" k0="" nseen=0 line part="" fd lp r
    local -a pid cpu0 cpul dl=()
    [ "$deadline" != 0 ] && dl=(--deadline-ms "$deadline")
    : >"$log"
    t0=$(bench_now_ms)
    LP_NUM_THREADS=$thr RTP_RC_VERBOSE=1 "$root/scripts/rtpara" -r "$n" -t "$dc" -q "$q" -i "$vol" \
        -w "$sz" --run-dir "$rd" -a --out "$out" --no-images --frames "$nf" -v \
        --timeout-ms 120000 "${dl[@]+"${dl[@]}"}" "$@" >"$log" 2>&1 &
    lp=$!
    launchers+=("$lp")
    exec {fd}<"$log"
    local found=0 polls=0
    while kill -0 "$lp" 2>/dev/null; do
        # the PIDs (found once: raycasters 0..n-1, the compositor at n, the
        # viewer at n + 1), then their CPU every 20 ms
        if { [ $found -lt "$n" ] || [ -z "${pid[n]:-}" ] || [ -z "${pid[n + 1]:-}" ]; } &&
            [ $((polls % 10)) -eq 0 ]; then
            found=0
            while read -r nm p; do
                case $nm in
                rc*) pid[${nm#rc}]=$p; found=$((found + 1)) ;;
                compositor) pid[n]=$p ;;
                viewer) pid[n + 1]=$p ;;
                esac
            done < <(bench_stages "$rd")
        fi
        polls=$((polls + 1))
        while IFS= read -r -u "$fd" line || { part+=$line; line=""; false; }; do
            line=$part$line part=
            case $line in "frame "*) nseen=$((nseen + 1)) && [ -n "$t_first" ] || t_first=$(bench_now_ms) ;; esac
            case $line in "frame "*DEGRADED*) ;; "frame "*) [ -n "$t_full" ] || t_full=$(bench_now_ms) ;; esac
        done
        if [ -z "$k0" ] && [ $nseen -gt 0 ] && [ $found -ge "$n" ]; then
            k0=$nseen
            for ((r = 0; r < n + 2; r++)); do bench_cpu "${pid[$r]:-0}"; cpu0[$r]=$REPLY; done
        fi
        for ((r = 0; r < n + 2; r++)); do
            [ -n "${pid[$r]:-}" ] || continue
            bench_cpu "${pid[$r]}"
            [ -n "$REPLY" ] && cpul[$r]=$REPLY
        done
        bench_sleep 0.02
    done
    wait "$lp"
    local st=$?
    exec {fd}<&-
    local ndone fps
    ndone=$(grep -c "^frame " "$log")
    fps=$(sed -n 's/.*median \([0-9.]*\) fps.*/\1/p' "$log" | tail -1)
    {
        echo "status=$st frames=$ndone fps=${fps:-0} first_ms=$(( ${t_first:-$t0} - t0 ))" \
            "full_ms=$([ -n "$t_full" ] && echo $((t_full - t0)) || echo -)" \
            "deg_all=$(grep -c '^frame .*DEGRADED' "$log")" \
            "reassign=$(sed -n 's/.* \([0-9]*\) reassignments.*/\1/p' "$log" | tail -1)" \
            "refetch=$(grep -c ': frame [1-9][0-9]* after the brick' "$log")"
        # /proc: mean CPU ms per frame after the first sample of the
        # processes FROM..TO-1 of cpu0/cpul ("-" where one is unknown)
        per_frame() {
            local list="" r
            for ((r = $1; r < $2; r++)); do
                if [ -n "${cpu0[$r]:-}" ] && [ -n "${cpul[$r]:-}" ] && [ "$ndone" -gt "${k0:-0}" ]; then
                    list+=" $(awk -v a="${cpu0[$r]}" -v b="${cpul[$r]}" -v k="$((ndone - k0))" \
                        'BEGIN { printf "%.2f", (b - a) / k }')"
                else
                    list+=" -"
                fi
            done
            echo "${list# }"
        }
        # the raycasters (0..n-1), then the compositor's and the viewer's
        echo "proc_cpu=$(per_frame 0 "$n")"
        local cv
        read -r -a cv <<<"$(per_frame "$n" $((n + 2)))"
        echo "proc_comp=${cv[0]} proc_view=${cv[1]}"
        # stats.tsv: frames 1.. ; per frame max and sum over ranks of
        # cpu_ms_R (if the columns exist) and of render_ms_R
        if [ -r "$out/stats.tsv" ]; then
            awk -F'\t' -v from="${BENCH_FROM:-1}" 'NR == 1 { for (i = 1; i <= NF; i++) {
                    if ($i ~ /^cpu_ms_/) c[++nc] = i; if ($i ~ /^render_ms_/) w[++nw] = i }
                    next }
                $1 + 0 < from { next }
                { m = s = 0; ok = nc > 0
                  for (j = 1; j <= nc; j++) { if ($c[j] == "-") { ok = 0; continue }
                      v = $c[j] + 0; s += v; if (v > m) m = v }
                  if (ok) { cm += m; cs += s; cn++ }
                  m = s = 0
                  for (j = 1; j <= nw; j++) { if ($w[j] == "-") continue
                      v = $w[j] + 0; s += v; if (v > m) m = v }
                  wm += m; ws += s; wn++
                  if ($NF != "-") deg++ }
                END { if (cn) printf "st_busy=%.2f st_sum=%.2f\n", cm / cn, cs / cn
                      else print "st_busy=- st_sum=-"
                      if (wn) printf "rd_busy=%.2f rd_sum=%.2f\n", wm / wn, ws / wn
                      else print "rd_busy=- rd_sum=-"
                      printf "degraded=%d\n", deg }' "$out/stats.tsv"
        else
            echo "st_busy=- st_sum=-"; echo "rd_busy=- rd_sum=-"; echo "degraded=-"
        fi
        echo "tex_mib=$(sed -n 's/.*: \([0-9.]*\) MiB texture.*/\1/p' "$log" | tr '\n' ' ')"
    } | tr '\n' ' ' >"$res"
    echo >>"$res"
    if [ "$st" -ne 0 ]; then
        echo "# $name: the launcher exited with $st; last lines:" >&2
        grep -v '^frame ' "$log" | tail -3 | sed 's/^/#   /' >&2
    fi
    launchers=("${launchers[@]/$lp/}")
}

# get NAME KEY: a field of NAME's result.
get() { sed -n "s/.*\\b$2=\\([^ ]*\\).*/\\1/p" "$T/$1.res" 2>/dev/null | head -1; }
# busy/sum over /proc ranks
proc_busy() { tr ' ' '\n' <<<"$(sed -n 's/.*proc_cpu=\([0-9. -]*\) proc_comp.*/\1/p' "$T/$1.res")" |
    awk '$1 != "-" && $1 != "" { if ($1 > m) m = $1; s += $1; n++ } END { if (n) printf "%.2f %.2f\n", m, s; else print "- -" }'; }
div() { awk -v a="$1" -v b="$2" 'BEGIN { if (a ~ /^[0-9.]+$/ && b ~ /^[0-9.]+$/ && b > 0) printf "%.2f", a / b; else print "-" }'; }

# ---- data ------------------------------------------------------------------
"$bin/rtp-phantom" --kind head --out "$T/head.nrrd" --quiet || exit 1 # 256x256x128 u16
datasets=("head:$T/head.nrrd:false:512x512")
[ -z "$quick" ] && datasets+=("head:$T/head.nrrd:false:1024x1024")
mri=/usr/share/mricron/templates/ch2.nii.gz
if [ -r "$mri" ]; then
    datasets+=("mri:$mri:true:512x512")
else
    echo "# SKIP the MRI brain: $mri missing (apt-get install mricron-data)"
fi

# ---- S(N), W(N) --------------------------------------------------------------
echo
echo "## Modeled speedup and total work (LP_NUM_THREADS=1 per raycaster, CPU ms per frame)"
printf '%-6s %-9s %-6s %-7s %2s | %8s %8s | %6s %6s %-7s %-6s | %6s %6s %-7s %-6s | %5s %8s\n' \
    data size decomp balance N "busy/p" "busy/st" "S/proc" "S/st" target verdict "W/proc" "W/st" \
    target verdict fps "re/dg/bf"
for ds in "${datasets[@]}"; do
    IFS=: read -r dname dvol dq dsz <<<"$ds"
    for dc in $decomps; do
        bals=(on)
        [ $balance_ok -eq 1 ] && bals=(on off)
        for bal in "${bals[@]}"; do
            extra=()
            [ "$bal" = off ] && extra=(--balance off)
            [ $balance_ok -eq 0 ] && bal="(none)"
            for n in $ns; do
                nm=$dname-$dsz-$dc-${bal//[()]/}-$n
                run "$nm" 1 "$dvol" "$dq" "$dc" "$n" "$dsz" "$frames" "${extra[@]+"${extra[@]}"}"
            done
            one=$dname-$dsz-$dc-${bal//[()]/}-1
            read -r p1 _ < <(proc_busy "$one")
            s1=$(get "$one" st_busy)
            for n in $ns; do
                nm=$dname-$dsz-$dc-${bal//[()]/}-$n
                read -r pb ps < <(proc_busy "$nm")
                sb=$(get "$nm" st_busy) ss=$(get "$nm" st_sum)
                Sp=$(div "$p1" "$pb") Ss=$(div "$s1" "$sb")
                Wp=$(div "$ps" "$p1") Ws=$(div "$ss" "$s1")
                Sv=$Ss; [ "$Sv" = - ] && Sv=$Sp
                Wv=$Ws; [ "$Wv" = - ] && Wv=$Wp
                st=- sv=- wt=- wv=-
                case $dc:$n in
                screen:4) st=">=3.7" wt="<=1.08" ;;
                screen:8) st=">=7.0" ;;
                object:4) st=">=3.0" wt="<=1.35" ;;
                object:8) st=">=5.5" ;;
                esac
                [ "$st" != - ] && sv=$(bench_verdict "$Sv" "${st:0:2}" "${st:2}")
                [ "$wt" != - ] && wv=$(bench_verdict "$Wv" "${wt:0:2}" "${wt:2}")
                printf '%-6s %-9s %-6s %-7s %2s | %8s %8s | %6s %6s %-7s %-6s | %6s %6s %-7s %-6s | %5s %8s\n' \
                    "$dname" "$dsz" "$dc" "$bal" "$n" "$pb" "$sb" "$Sp" "$Ss" "$st" "$sv" "$Wp" "$Ws" \
                    "$wt" "$wv" "$(get "$nm" fps)" \
                    "$(get "$nm" reassign)/$(get "$nm" deg_all)/$(get "$nm" refetch)"
            done
        done
    done
done
echo "(busy/p: the busiest rank's mean CPU ms/frame from /proc; busy/st: mean over frames of the"
echo " busiest rank's cpu_ms from stats.tsv, '-' where rtp-snap writes no cpu_ms columns;"
echo " fps: rtp-snap's median, 1 thread per rank on $(nproc) shared cores; re/dg/bf: reassignments,"
echo " degraded frames and bricks fetched after frame 0 (object space: the balanced split moved);"
echo " compositor deadline ${deadline} ms (0: adaptive))"

# ---- the same at a near-still orbit (head, 512^2) -----------------------------
# What this machine allows, apart from the balancer's lag: on a 16-frame
# orbit the split is sized from a picture 22.5-45 degrees away; here the view
# moves 1 degree a frame, so what is left over is the work that adding ranks
# adds (W) and the noise of each rank's CPU (busiest/mean with the lag
# gone). Reported, no target: the table above holds the verdicts.
still=${BENCH_STILL_FRAMES:-360}
if [ -z "$quick" ] && [ "$still" != 0 ]; then
    echo
    echo "## Near-still orbit: $still frames (360/$still degrees a frame), head 512^2, balance on"
    printf '%-6s %2s | %8s %8s | %6s %6s %10s | %6s %6s\n' decomp N "busy/st" "sum/st" S W \
        "busy/mean" "S($frames)" "W($frames)"
    sns=""
    for n in 1 4 8; do
        case " $ns " in *" $n "*) sns+=" $n" ;; esac
    done
    for dc in $decomps; do
        for n in $sns; do
            run "still-$dc-$n" 1 "$T/head.nrrd" false "$dc" "$n" 512x512 "$still"
        done
        s1=$(get "still-$dc-1" st_busy)
        for n in $sns; do
            sb=$(get "still-$dc-$n" st_busy) ss=$(get "still-$dc-$n" st_sum)
            o=head-512x512-$dc-on
            printf '%-6s %2s | %8s %8s | %6s %6s %10s | %6s %6s\n' "$dc" "$n" "$sb" "$ss" \
                "$(div "$s1" "$sb")" "$(div "$ss" "$s1")" \
                "$(awk -v b="$sb" -v s="$ss" -v n="$n" 'BEGIN { if (b ~ /^[0-9.]+$/ && s > 0)
                    printf "%.3f", b * n / s; else print "-" }')" \
                "$(div "$(get "$o-1" st_busy)" "$(get "$o-$n" st_busy)")" \
                "$(div "$(get "$o-$n" st_sum)" "$(get "$o-1" st_sum)")"
        done
    done
    echo "(stats.tsv cpu_ms from frame ${BENCH_FROM:-1}; S($frames), W($frames): the $frames-frame orbit's, from the"
    echo " table above; a balancer without lag reaches at most N / (W x busy/mean) of the still rows)"
fi

# ---- real wall fps and pipeline overhead (head, 512^2) ------------------------
echo
echo "## Real wall fps on $(nproc) cores: -r 2 (LP_NUM_THREADS=1 each) against -r 1 (LP_NUM_THREADS=2)"
printf '%-7s %8s %8s %7s %-7s %-6s\n' decomp "fps r1t2" "fps r2t1" ratio target verdict
for dc in $decomps; do
    run "wall1-$dc" 2 "$T/head.nrrd" false "$dc" 1 512x512 "$frames"
    run "wall2-$dc" 1 "$T/head.nrrd" false "$dc" 2 512x512 "$frames"
    f1=$(get "wall1-$dc" fps) f2=$(get "wall2-$dc" fps) ratio=$(div "$f2" "$f1")
    printf '%-7s %8s %8s %7s %-7s %-6s\n' "$dc" "$f1" "$f2" "$ratio" ">=1.0" "$(bench_verdict "$ratio" ">=" 1.0)"
done

echo
echo "## Pipeline overhead: -r 1 end to end (1000 / median fps) against the raycaster alone"
echo "##   (its own CPU ms/frame from /proc and its render_ms from stats.tsv), LP_NUM_THREADS=1"
printf '%-9s %9s %9s %9s %9s %9s %9s %9s %-6s %-6s\n' size "frame ms" "rc cpu" "rc render" "ovh/cpu" \
    "ovh/rnd" "comp cpu" "view cpu" target verdict
for sz in 512x512 1024x1024; do
    [ -n "$quick" ] && [ $sz = 1024x1024 ] && continue
    run "ovh-$sz" 1 "$T/head.nrrd" false screen 1 "$sz" "$frames"
    fps=$(get "ovh-$sz" fps)
    fms=$(awk -v f="$fps" 'BEGIN { if (f > 0) printf "%.2f", 1000 / f; else print "-" }')
    read -r pc _ < <(proc_busy "ovh-$sz")
    rr=$(get "ovh-$sz" rd_busy)
    o1=$(awk -v a="$fms" -v b="$pc" 'BEGIN { if (b > 0 && a > 0) printf "%.1f", 100 * (a - b) / b; else print "-" }')
    o2=$(awk -v a="$fms" -v b="$rr" 'BEGIN { if (b > 0 && a > 0) printf "%.1f", 100 * (a - b) / b; else print "-" }')
    ccpu=$(get "ovh-$sz" proc_comp) vcpu=$(get "ovh-$sz" proc_view)
    o3=$(awk -v a="$ccpu" -v b="$vcpu" -v c="$pc" 'BEGIN { if (c > 0 && a ~ /^[0-9.]+$/ && b ~ /^[0-9.]+$/)
        printf "%.1f", 100 * (a + b) / c; else print "-" }')
    printf '%-9s %9s %9s %9s %8s%% %8s%% %9s %9s %-6s %-6s\n' "$sz" "$fms" "$pc" "$rr" "$o1" "$o2" \
        "$ccpu" "$vcpu" "<=3%" "$(bench_verdict "$o2" "<=" 3)"
    echo "  the compositor's and the viewer's CPU per frame: $o3 % of the raycaster's (/proc)"
done
echo "(verdict on ovh/rnd: the frame time over the raycaster's own render_ms, wall: on shared"
echo " cores both include waiting for a core; the CPU line says what the rest of the pipeline costs)"

# ---- 512^3 u16 ---------------------------------------------------------------
if [ "${BENCH_BIG:-1}" != 0 ]; then
    echo
    echo "## 512^3 u16 head phantom (object space, -q false, 512^2)"
    big=$(bench_phantom 512) || { echo "bench: cannot write the 512^3 phantom" >&2; exit 1; }
    cat "$big" >/dev/null
    for i in 1 2; do
        lm=$("$bin/rtp-loader" --load-only -q false --session "scal$$-$i" "$big" 2>/dev/null |
            sed -n 's/^load_ms: //p')
        echo "loader load time (--load-only, warm page cache, try $i): ${lm:-?} ms"
    done
    bigf=$([ -n "$quick" ] && echo 4 || echo 8)
    for n in 2 4; do
        run "big-$n" 1 "$big" false object "$n" 512x512 "$bigf"
    done
    first=$(get big-2 full_ms)
    printf 'first complete image after the launcher starts, -r 2: %s ms (target <= 2000: %s)\n' "$first" \
        "$(bench_verdict "$first" "<=" 2000)"
    for n in 2 4; do
        echo "fps at 512^2, -r $n object: $(get "big-$n" fps) (report); first frame $(get "big-$n" first_ms) ms," \
            "first complete $(get "big-$n" full_ms) ms, $(get "big-$n" deg_all) degraded;" \
            "texture per rank (MiB, from RTP_RC_VERBOSE): $(sed -n 's/.*tex_mib=\(.*\)$/\1/p' "$T/big-$n.res")"
    done
    echo "(the whole volume is 256 MiB; each rank should hold about 256/N MiB plus ghosts)"
    if [ -z "$quick" ]; then
        echo
        echo "## 1024^3 u16 head phantom (2 GiB; object space, -q false, 512^2, 4 frames)"
        huge=$(bench_phantom 1024) || { echo "bench: cannot write the 1024^3 phantom" >&2; exit 1; }
        cat "$huge" >/dev/null
        lm=$("$bin/rtp-loader" --load-only -q false --session "scal$$-h" "$huge" 2>/dev/null |
            sed -n 's/^load_ms: //p')
        echo "loader load time (--load-only): ${lm:-?} ms"
        for n in 4 8; do
            run "huge-$n" 1 "$huge" false object "$n" 512x512 4 -s 1024x1024x1024 --timeout-ms 300000
            echo "-r $n object: status $(get "huge-$n" status), $(get "huge-$n" frames) frames," \
                "first frame $(get "huge-$n" first_ms) ms, first complete $(get "huge-$n" full_ms) ms," \
                "$(get "huge-$n" deg_all) degraded, fps $(get "huge-$n" fps);" \
                "texture per rank (MiB): $(sed -n 's/.*tex_mib=\(.*\)$/\1/p' "$T/huge-$n.res")"
        done
        echo "(each rank should hold about 2048/N MiB plus ghosts)"
    fi
fi
