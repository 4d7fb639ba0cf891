#!/usr/bin/env bash
# tests/pipeline/balance.sh: the cost-balanced kd split through scripts/rtpara.
# A 64^3 head phantom at 128x96 (not square: cuts along both axes), a
# 12-frame orbit through rtp-raycaster: 4 and 5 ranks with --balance on give
# PNGs and depth byte-identical to one raycaster's, frame by frame, and the
# tiles did move (the rays each rank marched, stats.tsv pixels_R, differ from
# those of the equal grid of --balance off from frame 2 on, the first frame
# sized from a measurement), sized from the loader's max grid per view and,
# against a loader without one, from the pictures. Object space the same
# way: 4 and 5 ranks with --balance on give one raycaster's pictures (to
# the last bits of colour and depth), and the orbit around z gets slabs
# across z (every brick
# fetched spans the whole x and y of the volume, from frame 0 on: rtp-snap
# tells the driver its orbit) where --balance off keeps the 2x2 columns;
# nothing left behind.
set -u
. "$(dirname "$0")/lib.sh"
if ! { [ -x "$BIN/rtp-raycaster" ] && [ -x "$BIN/rtp-loader" ] && [ -x "$BIN/rtp-phantom" ]; }; then
    skip "balance: rtp-raycaster, rtp-loader and rtp-phantom not all built"
    exit 0
fi
T=$TMPB/balance.$$
mkdir -p "$T"
"$BIN/rtp-phantom" --kind head --sizes 64x64x64 --out "$T/head.nrrd" --quiet
N=12

run() { # name nrc [rtp-snap args]
    local name=$1 n=$2 dc=screen
    shift 2
    case $name in obj-*) dc=object ;; esac
    RTP_RC_VERBOSE=1 "$LAUNCHER" --run-dir "$T/run-$name" -r "$n" -t $dc -i "$T/head.nrrd" -w 128x96 \
        -a --out "$T/$name" --frames $N --timeout-ms 60000 --deadline-ms 20000 "$@" \
        >"$T/$name.log" 2>&1
    ok $? "$name: $n raycasters, launcher exits 0 ($(tail -1 "$T/$name.log"))"
    check_clean "$T/run-$name" "$name"
    grep -q ', 0 degraded' "$T/$name.log"
    ok $? "$name: no frame degraded"
}
# same REF OTHER: every frame's PNG and PFM byte-identical
same() {
    local i f bad=0
    for ((i = 0; i < N; i++)); do
        f=frame-$(printf %04u $i)
        "$BIN/imgcmp" --tol 1 --frac 1 "$T/$1/$f.png" "$T/$2/$f.png" >/dev/null && cmp -s "$T/$1/$f.pfm" "$T/$2/$f.pfm" ||
            bad=$((bad + 1))
    done
    [ $bad -eq 0 ]
    ok $? "$2: all $N frames' PNG and depth byte-identical to $1's ($bad differ)"
}
# moved ON OFF: frames from 2 on where some rank's pixels_R differs
moved() {
    paste "$T/$1/stats.tsv" "$T/$2/stats.tsv" | awk -F'\t' 'NR == 1 { h = NF / 2
            for (i = 1; i <= h; i++) if ($i ~ /^pixels_/) p[++n] = i; next }
        $1 >= 2 { for (j = 1; j <= n; j++) if ($p[j] != $(p[j] + h)) { d++; break } }
        END { print d + 0 }'
}

run ref 1
run on4 4 -v
run off4 4 --balance off
run on5 5
# a loader from before OCC_MAX_REQ (one without grids answers it with an
# ERROR, as such a loader does): the tiles are sized from the pictures
RTP_LOADER_NO_OCC=1 run old4 4 -v
same ref on4
same ref on5
same ref off4
same ref old4
m=$(moved on4 off4)
[ "$m" -ge $((N / 2)) ]
ok $? "on4: the kd tiles moved off the equal grid in $m of frames 2..$((N - 1)) (want >= $((N / 2)))"
grep -q "driver: max grid .* screen tiles sized per view" "$T/on4.log"
ok $? "on4: the driver sizes the tiles from the loader's max grid ($(grep -m1 'driver: .*max grid' "$T/on4.log"))"
grep -q "driver: no max grid from the loader: .*no occlusion grid" "$T/old4.log"
ok $? "old4: without the loader's grid the driver says so ($(grep -m1 'driver: .*max grid' "$T/old4.log"))"
m=$(moved old4 off4)
[ "$m" -ge $((N / 2)) ]
ok $? "old4: the tiles, sized from the pictures, moved off the equal grid in $m frames"
# before any measurement, frame 0 is sized from the view's cost map
# (rtp_driver_map_geo), or without the loader's grid from the region's
# footprint (rtp_driver_map_prior): with the footprint, the rays each rank
# marched, which enter the region's box, come out within 20 % of each
# other; the cost map weighs the rays that meet the blocks the surface may
# pass through 5.6 times those that only meet the box, so it spreads the
# rays wider, but less than the equal grid of --balance off on the same
# view
spread() { # name: max/min of frame 0's pixels_R
    awk -F'\t' 'NR == 1 { for (i = 1; i <= NF; i++) if ($i ~ /^pixels_/) p[++n] = i; next }
        $1 == 0 { lo = hi = $p[1]; for (j = 2; j <= n; j++) { v = $p[j]
            if (v < lo) lo = v; if (v > hi) hi = v }
            printf "%.3f", (lo > 0 ? hi / lo : 99) }' "$T/$1/stats.tsv"
}
s_on=$(spread on4) s_old=$(spread old4) s_off=$(spread off4)
awk -v a="$s_old" -v b="$s_off" 'BEGIN { exit !(a <= 1.2 && a < b) }'
ok $? "old4: frame 0's rays marched per rank within 20 % (max/min $s_old; equal grid $s_off)"
awk -v a="$s_on" -v b="$s_off" 'BEGIN { exit !(a < b) }'
ok $? "on4: frame 0's rays marched per rank closer than the equal grid's (max/min $s_on; $s_off)"

# slabs NAME: "all" when every brick fetched after frame 0 spans the
# volume's x and y, else the first that does not ("none" if none fetched)
slabs() {
    awk 'BEGIN { r = "none" }
        /brick origin .* size / { for (i = 1; i <= NF; i++) if ($i == "size") s = $(i + 1)
            if (++n <= nr) next
            split(s, d, "x"); if (r == "none") r = "all"
            if ((d[1] != 64 || d[2] != 64) && r == "all") r = s }
        END { print r }' nr="$2" "$T/$1.log"
}
run obj-ref 1
run obj-on4 4
run obj-off4 4 --balance off
run obj-on5 5
# osame REF OTHER: every frame's PNG within one level of 255 in every
# pixel, its depth within 1e-5 relative (a brick's samples are taken at the
# same world points, but the hit's refinement and normal run in the
# brick's texture coordinates: last-bit differences, now and then a
# colour rounded the other way, as tests/pipeline/e2e.sh allows)
osame() {
    local i f bad=0
    for ((i = 0; i < N; i++)); do
        f=frame-$(printf %04u $i)
        "$BIN/imgcmp" --tol 1 --frac 1 "$T/$1/$f.png" "$T/$2/$f.png" >/dev/null &&
            "$BIN/imgcmp" --rel 1 --tol 1e-5 --frac 1 "$T/$1/$f.pfm" "$T/$2/$f.pfm" >/dev/null ||
            bad=$((bad + 1))
    done
    [ $bad -eq 0 ]
    ok $? "$2: all $N frames' PNG within 1 of $1's, depth within 1e-5 relative ($bad differ)"
}
osame obj-ref obj-on4
osame obj-ref obj-on5
osame obj-ref obj-off4
# rtp-snap tells the driver its orbit ahead (rtp_driver_expect_views):
# slabs from frame 0 on
sl=$(slabs obj-on4 0)
[ "$sl" = all ]
ok $? "obj-on4: every brick fetched, frame 0 on, a slab across z, the whole 64x64 of x and y ($sl)"
sl=$(slabs obj-on5 0)
[ "$sl" = all ]
ok $? "obj-on5: slabs across z too ($sl)"
sl=$(slabs obj-off4 0)
[ "$sl" != all ] && [ "$sl" != none ]
ok $? "obj-off4: --balance off keeps the columns (a brick of $sl)"

# The adaptive deadline: a request whose balanced split gives some rank a
# new brick (which it fetches and uploads first) goes out with the join
# deadline, as for a rank back in the table, and so does every request
# until a frame with the new bricks is complete. Without it, such a
# faultless run of the MRI brain at 4 ranks had 2 degraded frames and 2
# reassignments.
run_ad() { # name nrc [rtp-snap args]
    local name=$1 n=$2
    shift 2
    RTP_RC_VERBOSE=1 "$LAUNCHER" --run-dir "$T/run-$name" -r "$n" -t object -i "$T/head.nrrd" \
        -w 128x96 -a --out "$T/$name" --frames $((2 * N)) --timeout-ms 60000 -v "$@" >"$T/$name.log" 2>&1
    ok $? "$name: $n raycasters, adaptive deadline, launcher exits 0 ($(tail -1 "$T/$name.log"))"
    check_clean "$T/run-$name" "$name"
}
# 24 frames: in 2 of 4 make check runs no plane moved in 12
run_ad obj-ad4 4
# the frames after 0 on which some rank uploaded a new brick, and the
# driver's word on each (its deadline, or "none")
fetches=$(awk '/rtp-raycaster [0-9]+: frame [0-9]+ after the brick/ { f = $4; if (f > 0) print f }' \
    "$T/obj-ad4.log" | sort -un | tr '\n' ' ')
bad=0 nf=0
for f in $fetches; do
    nf=$((nf + 1))
    dl=$(awk -v f="$f" '$1 == "driver:" && $2 == "frame" && $3 == f && $4 == "moves" { print $7 }' "$T/obj-ad4.log")
    [ -n "$dl" ] && [ "$dl" -ge 2000 ] || bad=$((bad + 1))
done
if [ $nf -eq 0 ]; then
    skip "obj-ad4: no brick moved after frame 0 in this run: the join deadline was not exercised"
else
    [ $bad -eq 0 ]
    ok $? "obj-ad4: the $nf frames with a new brick (${fetches% }) went out with a deadline >= 2000 ms ($bad did not)"
fi
