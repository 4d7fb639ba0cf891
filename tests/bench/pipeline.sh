#!/usr/bin/env bash
# tests/bench/pipeline.sh (make bench): frame rates of the whole pipeline for
# 1-4 raycasters, screen and object space, at 512^2 and 800^2 (laid out like
# the seed's tables 6.1 and 6.2), composite time, pipeline overhead against
# the raycaster's own render time, and peak memory (PSS) of all processes.
# Env: BENCH_FRAMES (default 12), BENCH_MAX_RC (default 4), BENCH_QUICK=1.
set -u
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
bin=${RTP_BIN:-$root/bin}
export RTP_BIN=$bin
frames=${BENCH_FRAMES:-12}
maxrc=${BENCH_MAX_RC:-4}
T=$(mktemp -d /tmp/rtp-bench-pipeline.XXXXXX)
trap 'rm -rf "$T"' EXIT
for p in rtp-loader rtp-raycaster rtp-compositor rtp-snap rtp-phantom test-pipeline-composite; do
    [ -x "$bin/$p" ] || { echo "bench: $bin/$p missing (make first)"; exit 1; }
done
echo "# machine: $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg) (shared with other work)"

"$bin/rtp-phantom" --kind head --out "$T/head.nrrd" --quiet || exit 1 # 256x256x128 u16
datasets=("head:$T/head.nrrd:false")
mri=/usr/share/mricron/templates/ch2.nii.gz
[ -r "$mri" ] && datasets+=("mri-brain:$mri:true")
sizes=(512x512 800x800)
[ -n "${BENCH_QUICK:-}" ] && sizes=(512x512)

# run NAME VOLUME QUANT DECOMP NRC SIZE -> prints "fps render_ms composite_ms interval_ms"
run() {
    local name=$1 vol=$2 q=$3 dc=$4 n=$5 sz=$6
    shift 6
    local out=$T/$name
    "$root/scripts/rtpara" -r "$n" -t "$dc" -q "$q" -i "$vol" -w "$sz" --run-dir "$T/run-$name" \
        -a --out "$out" --frames "$frames" --timeout-ms 120000 "$@" >"$T/$name.log" 2>&1 || {
        echo "0 0 0 0"; return; }
    local fps
    fps=$(sed -n 's/.*median \([0-9.]*\) fps.*/\1/p' "$T/$name.log" | tail -1)
    # medians over frames 2.. (frame 0 uploads bricks): slowest rank's
    # render time, composite time
    awk -F'\t' -v fps="$fps" 'NR == 1 { for (i = 1; i <= NF; i++) rc[i] = $i ~ /^render_ms_/ }
        NR > 2 {
            m = 0; for (i = 4; i < NF; i++) if (rc[i] && $i != "-" && $i + 0 > m) m = $i + 0
            r[++n] = m; c[n] = $3 + 0; t[n] = $2 + 0 }
        function med(a, n,   i, j, x) {
            for (i = 2; i <= n; i++) { x = a[i]; for (j = i - 1; j > 0 && a[j] > x; j--) a[j + 1] = a[j]; a[j + 1] = x }
            return n ? (n % 2 ? a[(n + 1) / 2] : (a[n / 2] + a[n / 2 + 1]) / 2) : 0 }
        END { printf "%s %.2f %.3f %.2f\n", fps, med(r, n), med(c, n), med(t, n) }' "$out/stats.tsv"
}

declare -A FPS
for ds in "${datasets[@]}"; do
    IFS=: read -r dname dvol dq <<<"$ds"
    for dc in screen object; do
        for sz in "${sizes[@]}"; do
            for ((n = 1; n <= maxrc; n++)); do
                r=$(run "$dname-$dc-$sz-$n" "$dvol" "$dq" "$dc" "$n" "$sz")
                FPS[$dname,$dc,$sz,$n]=$r
            done
        done
    done
done

for dc in screen object; do
    echo
    echo "Average frame rates (fps), $dc space decomposition, $frames-frame orbit, rtp-raycaster (OSMesa)"
    printf '%-10s %-10s' "Data set" "Resolution"
    for ((n = 1; n <= maxrc; n++)); do printf ' %9s' "$n rc"; done
    echo
    for ds in "${datasets[@]}"; do
        IFS=: read -r dname dvol dq <<<"$ds"
        for sz in "${sizes[@]}"; do
            printf '%-10s %-10s' "$dname" "${sz/x/×}"
            for ((n = 1; n <= maxrc; n++)); do
                printf ' %9s' "$(echo "${FPS[$dname,$dc,$sz,$n]}" | cut -d' ' -f1)"
            done
            echo
        done
    done
done

# Overhead: 1 raycaster, screen, writing stats.tsv only (PNG compression in
# the viewer would compete with llvmpipe for the two cores).
for ds in "${datasets[@]}"; do
    IFS=: read -r dname dvol dq <<<"$ds"
    for sz in "${sizes[@]}"; do
        FPS[$dname,ovh,$sz]=$(run "$dname-ovh-$sz" "$dvol" "$dq" screen 1 "$sz" --no-images --in-flight 1)
        FPS[$dname,ovh2,$sz]=$(run "$dname-ovh2-$sz" "$dvol" "$dq" screen 1 "$sz" --no-images --in-flight 2)
    done
done
echo
echo "Pipeline overhead per frame against the raycaster's own render time (1 raycaster, screen):"
printf '%-10s %-10s %-9s %10s %10s %10s %9s\n' "Data set" "Resolution" "in flight" "render ms" "frame ms" "composite" "overhead"
for ds in "${datasets[@]}"; do
    IFS=: read -r dname dvol dq <<<"$ds"
    for sz in "${sizes[@]}"; do
        for k in ovh ovh2; do
            read -r fps rms cms tms <<<"${FPS[$dname,$k,$sz]}"
            per=$(awk -v f="$fps" 'BEGIN { if (f > 0) printf "%.2f", 1000 / f; else print 0 }')
            ov=$(awk -v p="$per" -v r="$rms" 'BEGIN { if (r > 0) printf "%+.1f%%", 100 * (p - r) / r; else print "?" }')
            printf '%-10s %-10s %-9s %10s %10s %10s %9s\n' "$dname" "$sz" "$([ $k = ovh ] && echo 1 || echo 2)" \
                "$rms" "$per" "$cms" "$ov"
        done
    done
done
echo "(frame ms = 1000 / median fps at rtp-snap, stats.tsv only; render ms = the raycaster's median render_ms;"
echo " target: overhead <= 5% at 512x512)"

echo
"$bin/test-pipeline-composite" | grep '^# composite' | sed 's/^# /Composite time: /'
echo "(target: <= 10 ms for 4 framelets of 1024x1024 on one core)"
r=$(run comp1024 "$T/head.nrrd" false object "$maxrc" 1024x1024)
echo "Composite time in the pipeline, $maxrc bricks at 1024x1024 (median composite_ms): $(echo "$r" | cut -d' ' -f3) ms"

# Peak memory: the sum over every pipeline process of its proportional set
# size (shared memory counted once), sampled every 50 ms.
echo
for n in 1 2; do
    name=mem$n
    "$root/scripts/rtpara" -r $n -q false -i "$T/head.nrrd" -w 512x512 --run-dir "$T/run-$name" \
        -a --out "$T/$name" --frames "$frames" --timeout-ms 120000 >"$T/$name.log" 2>&1 &
    lp=$!
    peak=0 peak_rss=0
    declare -A per=()
    while kill -0 $lp 2>/dev/null; do
        s=0 srss=0
        for p in $(pgrep -f -- "$T/run-$name" 2>/dev/null); do
            v=$(awk '/^Pss:/ {print $2}' /proc/$p/smaps_rollup 2>/dev/null)
            w=$(awk '/^VmRSS:/ {print $2}' /proc/$p/status 2>/dev/null)
            s=$((s + ${v:-0})); srss=$((srss + ${w:-0}))
            c=$({ tr '\0' ' ' </proc/$p/cmdline; } 2>/dev/null | awk '{n = $1; sub(".*/", "", n); print n}')
            [ -n "$c" ] && [ "${v:-0}" -gt "${per[$c]:-0}" ] && per[$c]=$v
        done
        [ $s -gt $peak ] && peak=$s
        [ $srss -gt $peak_rss ] && peak_rss=$srss
        sleep 0.05
    done
    wait $lp
    echo "Peak memory of the whole pipeline with $n raycaster(s) (256x256x128 u16 served as u16,"
    echo "512x512): $((peak / 1024)) MB PSS (shared pages counted once; sum of RSS $((peak_rss / 1024)) MB);"
    echo "  target <= 125 MB. Peak PSS per program (MB):$(for k in "${!per[@]}"; do printf ' %s %d' "$k" $((per[$k] / 1024)); done)"
    unset per
done
