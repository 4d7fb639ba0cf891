#!/usr/bin/env bash
# tests/bench/balance.sh (make bench): screen-space load balance. The phantom
# head (256x256x128) at 512x512, an orbit of BENCH_FRAMES (16) frames, N = 2
# and 4 raycasters with one llvmpipe thread each, --balance on and off. Per
# frame from frame 3 on: the busiest rank's CPU time (cpu_ms, the cost the
# driver balances) over the mean of the ranks' (target <= 1.10 with balance
# on), and the same for the wall render time (render_ms: on a shared 2-core
# machine it includes waiting for a core, so read it with the load line
# printed first); each as the mean and the worst over the frames, with the
# median fps. Env: BENCH_NS ("2 4") the rank counts; BENCH_DATA=mri the MRI
# brain (/usr/share/mricron/templates/ch2.nii.gz, quantized) instead of the head.
set -u
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
bin=${RTP_BIN:-$root/bin}
export RTP_BIN=$bin
frames=${BENCH_FRAMES:-16}
T=$(mktemp -d /tmp/rtp-bench-balance.XXXXXX)
trap 'rm -rf "$T"' EXIT
for p in rtp-loader rtp-raycaster rtp-compositor rtp-snap rtp-phantom; do
    [ -x "$bin/$p" ] || { echo "bench: $bin/$p missing (make first)"; exit 1; }
done
echo "# machine: $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg) (shared with other work)"
vol=$T/head.nrrd q=false
if [ "${BENCH_DATA:-head}" = mri ]; then
    vol=/usr/share/mricron/templates/ch2.nii.gz q=true
    [ -r "$vol" ] || { echo "# SKIP the MRI brain: $vol missing (apt-get install mricron-data)"; exit 0; }
else
    "$bin/rtp-phantom" --kind head --out "$vol" --quiet || exit 1
fi
echo "# volume: $vol, 512x512, $frames frames"
printf '%-4s %-8s %8s %10s %10s %10s %10s %9s\n' N balance fps "cpu b/m" "cpu worst" "wall b/m" "wall worst" degraded
for n in ${BENCH_NS:-2 4}; do
    for bal in off on; do
        name=$n-$bal
        LP_NUM_THREADS=1 "$root/scripts/rtpara" -r "$n" -t screen -q "$q" -i "$vol" -w 512x512 \
            --run-dir "$T/run-$name" -a --out "$T/$name" --no-images --frames "$frames" \
            --timeout-ms 120000 --balance "$bal" >"$T/$name.log" 2>&1 || {
            echo "$name: failed: $(tail -1 "$T/$name.log")"; continue; }
        fps=$(sed -n 's/.*median \([0-9.]*\) fps.*/\1/p' "$T/$name.log" | tail -1)
        # columns by name: cpu_ms_R (the cost the driver balances) and
        # render_ms_R (wall); frames 3.. with every rank present
        awk -F'\t' -v fps="$fps" -v bal="$bal" -v n="$n" 'NR == 1 {
                for (i = 1; i <= NF; i++) {
                    if ($i ~ /^cpu_ms_/) c[++nc] = i
                    if ($i ~ /^render_ms_/) w[++nw] = i }
                next }
            $1 + 0 < 3 { next }
            { for (j = 1; j <= nc; j++) if ($c[j] == "-") { deg++; next }
              s = m = 0; for (j = 1; j <= nc; j++) { s += $c[j]; if ($c[j] > m) m = $c[j] }
              r = m / (s / nc); ct += r; if (r > cw) cw = r
              s = m = 0; for (j = 1; j <= nw; j++) { s += $w[j]; if ($w[j] > m) m = $w[j] }
              r = m / (s / nw); wt += r; if (r > ww) ww = r; k++ }
            END { printf "%-4s %-8s %8s %10.3f %10.3f %10.3f %10.3f %9d\n", n, bal, fps,
                      k ? ct / k : 0, cw, k ? wt / k : 0, ww, deg }' "$T/$name/stats.tsv"
    done
done
echo "(b/m: the busiest rank's CPU (cpu_ms) or wall (render_ms) per frame over the ranks' mean,"
echo " averaged over frames 3..; worst: the largest; target cpu b/m <= 1.10 with balance on;"
echo " degraded: frames 3.. where a rank's framelet was missing, left out)"
