#!/usr/bin/env bash
# scripts/demo.sh (make demo): runs the pipeline on Debian's mricron-data MRI
# brain (else a generated head phantom): the viewer where a display exists,
# otherwise an orbit of PNGs in ./out/demo/ and the median fps, and a second
# orbit of the head phantom with a translucent skin over the opaque skull in
# ./out/demo-surfaces/ (several surfaces, docs/CONVENTIONS.md).
set -u
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bin=${RTP_BIN:-$root/bin}
frames=${DEMO_FRAMES:-36}
size=${DEMO_SIZE:-512x512}
nrc=${DEMO_RAYCASTERS:-2}
data=/usr/share/mricron/templates/ch2.nii.gz
what="the MRI brain of Debian's mricron-data ($data)"
if [ ! -r "$data" ]; then
    if [ ! -x "$bin/rtp-phantom" ]; then
        echo "demo: neither $data (apt-get install mricron-data) nor $bin/rtp-phantom is there" >&2
        exit 1
    fi
    mkdir -p out
    data=out/demo-head.nrrd
    what="a generated CT-like head phantom ($data)"
    if [ ! -s "$data" ]; then
        "$bin/rtp-phantom" --kind head --out "$data" || { echo "demo: rtp-phantom failed" >&2; exit 1; }
    fi
fi
display=0
if [ -n "${DISPLAY:-}" ] && [ -x "$bin/rtp-viewer" ]; then
    if ! command -v xdpyinfo >/dev/null || xdpyinfo >/dev/null 2>&1; then display=1; fi
fi
if [ $display -eq 1 ]; then
    echo "demo: opening rtp-viewer on $what with $nrc raycasters"
    exec "$root/scripts/rtpara" -r "$nrc" -i "$data" -w "$size" --viewer rtp-viewer
fi
out=out/demo
rm -rf "$out"
echo "demo: no display: rendering an orbit of $frames frames ($size) of $what with $nrc raycasters"
log=$(mktemp)
"$root/scripts/rtpara" -r "$nrc" -i "$data" -w "$size" --viewer rtp-snap \
    -a --out "$out" --frames "$frames" --deadline-ms 30000 2>&1 | tee "$log"
st=${PIPESTATUS[0]}
if [ "$st" -ne 0 ]; then
    rm -f "$log"
    echo "demo: the pipeline failed (status $st)" >&2
    exit "$st"
fi
fps=$(sed -n 's/.*median \([0-9.]*\) fps.*/\1/p' "$log" | tail -1)
rm -f "$log"
echo
echo "demo: $frames pictures in $(cd "$out" && pwd)/ (frame-0000.png ... frame-$(printf %04d $((frames - 1))).png,"
echo "      depth as .pfm, frame times in stats.tsv); median ${fps:-?} fps"
# the second orbit: skin at opacity 0.3 over the skull, on the phantom
[ -x "$bin/rtp-phantom" ] || exit 0
head=out/demo-head.nrrd
if [ ! -s "$head" ]; then
    mkdir -p out
    "$bin/rtp-phantom" --kind head --out "$head" || { echo "demo: rtp-phantom failed" >&2; exit 1; }
fi
out2=out/demo-surfaces
rm -rf "$out2"
echo
echo "demo: a translucent skin (opacity 0.3) over the opaque skull of $head, $frames frames"
log=$(mktemp)
"$root/scripts/rtpara" -r "$nrc" -i "$head" -w "$size" --viewer rtp-snap \
    -a --out "$out2" --frames "$frames" --deadline-ms 30000 \
    --iso 550,1750 --opacity 0.3,1 --color d1806e,e6ccb2 2>&1 | tee "$log"
st=${PIPESTATUS[0]}
fps=$(sed -n 's/.*median \([0-9.]*\) fps.*/\1/p' "$log" | tail -1)
rm -f "$log"
[ "$st" -eq 0 ] || { echo "demo: the second orbit failed (status $st)" >&2; exit "$st"; }
echo "demo: $frames pictures in $(cd "$out2" && pwd)/; median ${fps:-?} fps"
