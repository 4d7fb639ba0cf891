#!/usr/bin/env bash
# Bench of several surfaces (issue 14, docs/CONVENTIONS.md "Several
# surfaces"): the 256x256x128 head phantom, skin at opacity 0.3 over the
# skull at 1, against the skull alone and the skin alone (opaque), CPU ms
# per frame at 512^2 in screen space and with 4 bricks (the framelets'
# sum), and the compositor core's merge + blend of the 4 bricks' framelets
# at 512^2 and 1024^2 (targets: <= 2.0 x the skull alone; <= 10 ms at
# 4 x 1024^2).
set -u
root=$(cd "$(dirname "$0")/../.." && pwd)
bin=${RTP_BIN:-$root/bin}
frames=${RTP_BENCH_FRAMES:-5}
echo "surfaces bench on $(nproc) cores, load: $(cut -d' ' -f1-3 /proc/loadavg)"
st=0
"$bin/rc-bench" --frames "$frames" --surfaces 512 || st=1
"$bin/rc-bench" --frames 3 --surfaces 1024 || st=1
exit $st
