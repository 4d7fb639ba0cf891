#!/usr/bin/env bash
# tests/bench/balance.sh (make bench): screen-space load balance. The phantom
# head (256x256x128) at 512x512, an orbit of BENCH_FRAMES (16) frames, N = 2
# and 4 raycasters with one llvmpipe thread each, --balance on and off. Per
# frame from frame 3 on: the busiest rank's render time over the mean of the
# ranks' (target <= 1.10 with balance on); printed as the mean and the worst
# over the frames, with the median fps. render_ms is wall time: on a shared
# 2-core machine it includes waiting for a core, so read the figures with
# the load line printed first.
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
"$bin/rtp-phantom" --kind head --out "$T/head.nrrd" --quiet || exit 1
printf '%-4s %-8s %10s %12s %12s\n' N balance fps "busy/mean" "worst"
for n in 2 4; do
    for bal in off on; do
        name=$n-$bal
        LP_NUM_THREADS=1 "$root/scripts/rtpara" -r "$n" -t screen -i "$T/head.nrrd" -w 512x512 \
            --run-dir "$T/run-$name" -a --out "$T/$name" --no-images --frames "$frames" \
            --timeout-ms 120000 --balance "$bal" >"$T/$name.log" 2>&1 || {
            echo "$name: failed: $(tail -1 "$T/$name.log")"; continue; }
        fps=$(sed -n 's/.*median \([0-9.]*\) fps.*/\1/p' "$T/$name.log" | tail -1)
        awk -F'\t' -v n="$n" -v fps="$fps" -v bal="$bal" 'NR > 4 && $NF == "-" {
                s = 0; m = 0
                for (i = 4; i < 4 + n; i++) { s += $i; if ($i > m) m = $i }
                r = m / (s / n); t += r; k++; if (r > w) w = r }
            END { printf "%-4s %-8s %10s %12.3f %12.3f\n", n, bal, fps, k ? t / k : 0, w }' \
            "$T/$name/stats.tsv"
    done
done
