#!/usr/bin/env bash
# Bench of one ray caster (in-process, OSMesa/llvmpipe): fps at 512^2 and
# 800^2 on the 256x256x128 head phantom (u8 as the loader serves by default,
# and u16) and on ch2.nii.gz when mricron-data is installed; Phong and
# curvature, cubic and trilinear, with and without skipping; fetches per
# pixel; upload / grid / render / readback; new-isovalue latency; peak RSS;
# CPU per frame summed over 1, 4 and 8 tiles / bricks (--split); where 4
# bricks' extra CPU goes (--causes: the march against llvmpipe's fixed
# costs); and that the proxy changes no pixel at 512^2 (exit 1 if it does).
set -u
root=$(cd "$(dirname "$0")/../.." && pwd)
bin=${RTP_BIN:-$root/bin}
export RTP_TMP=${RTP_TMP:-$(mktemp -d /tmp/rtp-bench.XXXXXX)}
args=()
ch2=/usr/share/mricron/templates/ch2.nii.gz
[ -r "$ch2" ] && args+=(--nifti "$ch2")
echo "raycaster bench on $(nproc) cores, load: $(cut -d' ' -f1-3 /proc/loadavg)"
echo "fps: mean wall-clock (draw + glFinish + readback); best: best frame;"
echo "cpu ms: process CPU time per frame, all llvmpipe threads; fps@2:"
echo "2000 / cpu ms, the rate if both cores were this renderer's;"
echo "fetch/px: logical 3D texture fetches per pixel (RTP_COUNT variant; the"
echo "64-tap derivatives at the hit count 64 unfiltered texel loads)"
"$bin/rc-bench" "${args[@]}"
st=$?
# the fixed cost per framelet: the head at 512^2 as 1 framelet, 4 and 8
# tiles, 4 and 8 bricks (footprints, and whole images as before them)
"$bin/rc-bench" --frames 4 --split || st=1
# where object space's extra CPU goes (issue 12's W(4)): 4 bricks of the
# head in the balanced slabs a 4-rank orbit settles on (RTP_RC_VERBOSE's
# boxes, ghosts off), seen from rtp-snap's distance (502 voxels, 1.96 times
# the head's extent), part by part against one whole image: the march and
# its hits divide among the bricks, llvmpipe's price per fragment and per
# framelet does not
out=$(RC_CAUSES_BOXES="0,0,0,256,256,46/0,0,46,256,256,25/0,0,71,256,256,23/0,0,94,256,256,34" \
    RC_CAUSES_DIST=1.96 LP_NUM_THREADS=1 "$bin/rc-bench" --frames 4 --causes 4) || st=1
echo "$out" | sed -n '1,10p'
# exactness at the bench's size: the proxy and the early rejection must not
# change a pixel of the head at 512^2 (a crack misses a few pixels in a
# million; test-raycaster-skip in make check renders these same 8 views)
out=$("$bin/rc-bench" --frames 8 --ab "" 2>&1)
echo "$out"
n=$(echo "$out" | sed -n 's/^A\/B pixels differing (colour or depth bits): \([0-9]*\) of.*/\1/p')
if [ "$n" != 0 ]; then
    echo "raycaster bench: proxy on and off differ in ${n:-?} pixels (want 0)" >&2
    st=1
fi
exit $st
