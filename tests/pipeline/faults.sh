#!/usr/bin/env bash
# tests/pipeline/faults.sh: the driver moves work off a dead rank and keeps
# no request lost. Stages started by hand (no launcher restarts), a 64^3 head
# phantom at 128x128 through rtp-raycaster:
#   balance   3 ranks, cost-balanced kd tiles: every PNG byte-identical to 1 rank's
#   kill      SIGKILL of rank 1 of 3: frames complete again on ranks 0 and 2
#             (rank 1 out), equal to 1 rank's, within a few frames
#   killobj   the same in object space (2 bricks; equal within imgcmp's tolerance)
#   stopcomp  the compositor SIGSTOPped 3 s: the FRAME_REQ is re-published
#             and the orbit finishes
#   pause     a raycaster SIGSTOPped 30 s: frames go on without it, and it is
#             back in the table after SIGCONT (~40 s)
set -u
. "$(dirname "$0")/lib.sh"
if ! { [ -x "$BIN/rtp-raycaster" ] && [ -x "$BIN/rtp-loader" ] && [ -x "$BIN/rtp-phantom" ]; }; then
    skip "faults: rtp-raycaster, rtp-loader and rtp-phantom not all built"
    exit 0
fi
T=$TMPB/faults.$$
mkdir -p "$T"
now_ms() { date +%s%3N; }
"$BIN/rtp-phantom" --kind head --sizes 64x64x64 --out "$T/head.nrrd" --quiet
SIZE=128x128

# start NAME NRC: loader, compositor, NRC raycasters; sets R, pids, rcpid[], comp
start() {
    R=$T/$1
    mkdir -p "$R/run"
    chmod 700 "$R/run"
    pids=() rcpid=()
    "$BIN/rtp-loader" --session "flt$$$1" --bind "ipc://$R/run/loader" --ctl "ipc://$R/run/ctl" \
        "$T/head.nrrd" 2>>"$R/loader.log" &
    pids+=($!)
    "$BIN/rtp-compositor" --framereq "ipc://$R/run/pub" --bind "ipc://$R/run/framelet" \
        --frame "ipc://$R/run/frames" --ctl "ipc://$R/run/ctl" 2>"$R/comp.log" &
    comp=$!
    pids+=($comp)
    local i
    for ((i = 0; i < $2; i++)); do
        "$BIN/rtp-raycaster" --rank $i --loader "ipc://$R/run/loader" \
            --framereq "ipc://$R/run/pub" --framelet "ipc://$R/run/framelet" \
            --ctl "ipc://$R/run/ctl" 2>>"$R/rc.log" &
        rcpid[$i]=$!
        pids+=($!)
    done
}
# snap NRC FRAMES ARGS...: rtp-snap in the background, verbose, into $R/snap.log
snap() {
    local n=$1 frames=$2
    shift 2
    "$BIN/rtp-snap" --pub "ipc://$R/run/pub" --frame-ep "ipc://$R/run/frames" \
        --ctl "ipc://$R/run/ctl" --loader "ipc://$R/run/loader" --raycasters "$n" \
        --size $SIZE --frames "$frames" --timeout-ms 30000 -v "$@" >"$R/snap.log" 2>&1 &
    snap_pid=$!
}
stop() {
    stages_stop
    stages_check_left "$(basename "$R")" "$R/run"
}
trap '[ -n "${snap_pid:-}" ] && kill -KILL "$snap_pid" 2>/dev/null; stages_on_exit' EXIT
wait_line() { stages_wait_log "$R/snap.log" "$1" "$2" "$snap_pid"; } # ere timeout_s
# same_as_ref DIR IDX...: frame-IDX.png in DIR byte-identical to the 1-rank one
same_as_ref() {
    local d=$1 i bad=0
    shift
    for i in "$@"; do
        cmp -s "$d/frame-$(printf %04u "$i").png" "$T/ref/out/frame-$(printf %04u "$i").png" ||
            bad=$((bad + 1))
    done
    return $bad
}

# --- the reference: one raycaster ---------------------------------------------
# 48 frames: at 10 ms a frame rtp-snap is some 10 frames past the one it
# printed when a kill lands; over 24, killobj once had 2 frames left after
# the driver took the rank out (it wants 5)
N=48
start ref 1
snap 1 $N --out "$T/ref/out"
wait $snap_pid
ok $? "ref: 1 raycaster, $N frames ($(tail -1 "$R/snap.log"))"
stop

# --- balance: 3 ranks, kd tiles sized from cost --------------------------------
start balance 3
snap 3 $N --out "$R/out" --balance on
wait $snap_pid
ok $? "balance: 3 raycasters, $N frames ($(tail -1 "$R/snap.log"))"
same_as_ref "$R/out" $(seq 0 $((N - 1)))
ok $? "balance: all $N PNGs byte-identical to the 1-raycaster images"
# the tiles moved: rank 1's render time share is not what equal tiles give
# (the head fills the middle) - its tile sizes come from the driver, so the
# table is seen in the per-rank times of stats.tsv
awk -F'\t' 'NR > 3 { for (r = 4; r <= 6; r++) { s += $r; if ($r > m) m = $r } ; w = m / (s / 3); if (w > worst) worst = w; s = 0; m = 0 } END { printf "%.3f\n", worst }' \
    "$R/out/stats.tsv" >"$R/worst"
pass "balance: busiest rank / mean render time from frame 3 on: $(cat "$R/worst") (a bench figure, not checked)"
stop

# --- kill: SIGKILL of rank 1 of 3 ----------------------------------------------
start kill 3
snap 3 $N --out "$R/out"
wait_line '^frame 6 ' 60
ok $? "kill: snap reached frame 6 with 3 raycasters"
kill -KILL "${rcpid[1]}"
wait "${rcpid[1]}" 2>/dev/null
wait $snap_pid
st=$?
ok $st "kill: rtp-snap finished the orbit ($(tail -1 "$R/snap.log"))"
grep -q "out of the table" "$R/snap.log"
ok $? "kill: the driver took rank 1 out ($(grep -m1 'out of the table' "$R/snap.log"))"
deg=$(awk -F'\t' 'NR > 1 && $NF != "-"' "$R/out/stats.tsv" | wc -l)
outf=$(awk -F'\t' 'NR > 1 && $(NF-1) == "1" && $NF == "-" { print $1 }' "$R/out/stats.tsv")
nout=$(echo $outf | wc -w)
[ "$deg" -ge 1 ] && [ "$deg" -le 3 ] && [ "$nout" -ge 5 ]
ok $? "kill: $deg degraded frames (1..3), then $nout complete frames with rank 1 out"
tail -3 "$R/out/stats.tsv" | awk -F'\t' '$NF != "-" { bad = 1 } END { exit bad }'
ok $? "kill: the last 3 frames are complete"
same_as_ref "$R/out" $outf
ok $? "kill: the $nout frames rendered by ranks 0 and 2 equal the 1-raycaster images"
grep -q -E ' [1-9][0-9]* reassignments' "$R/snap.log"
ok $? "kill: the summary counts the reassignment"
stop

# --- killobj: the same in object space: the region re-split into 2 bricks ------
start killobj 3
snap 3 $N --out "$R/out" --decomp object
wait_line '^frame 6 ' 60
ok $? "killobj: snap reached frame 6 with 3 bricks"
kill -KILL "${rcpid[1]}"
wait "${rcpid[1]}" 2>/dev/null
wait $snap_pid
ok $? "killobj: rtp-snap finished the orbit ($(tail -1 "$R/snap.log"))"
outf=$(awk -F'\t' 'NR > 1 && $(NF-1) == "1" && $NF == "-" { print $1 }' "$R/out/stats.tsv")
nout=$(echo $outf | wc -w)
bad=0
for i in $outf; do
    f=frame-$(printf %04u "$i").png
    "$BIN/imgcmp" --tol 2 --frac 0.999 "$T/ref/out/$f" "$R/out/$f" >/dev/null || bad=$((bad + 1))
done
[ "$nout" -ge 5 ] && [ $bad -eq 0 ]
ok $? "killobj: $nout complete frames on 2 bricks after the kill, $bad unlike the 1-raycaster image (tol 2, 99.9 %)"
stop

# --- stopcomp: the compositor SIGSTOPped for 3 s -------------------------------
start stopcomp 2
snap 2 $N --out "$R/out"
wait_line '^frame 6 ' 60
ok $? "stopcomp: snap reached frame 6"
kill -STOP $comp
sleep 3
nbefore=$(grep -c '^frame ' "$R/snap.log")
t_cont=$(now_ms)
kill -CONT $comp
t_next=
for ((i = 0; i < 500; i++)); do
    [ "$(grep -c '^frame ' "$R/snap.log")" -gt "$nbefore" ] && { t_next=$(now_ms); break; }
    sleep 0.01
done
wait $snap_pid
ok $? "stopcomp: rtp-snap finished the orbit ($(tail -1 "$R/snap.log"))"
grep -q -E ' [1-9][0-9]* re-published' "$R/snap.log"
ok $? "stopcomp: the unanswered FRAME_REQ was published again"
[ -n "$t_next" ] && [ $((t_next - t_cont)) -le 2000 ]
ok $? "stopcomp: the next frame came $((${t_next:-99999} - t_cont)) ms after SIGCONT (a broken re-send waits seconds)"
stop

# --- pause: a raycaster SIGSTOPped for 30 s ------------------------------------
start pause 2
snap 2 100000 --no-files
wait_line '^frame 6 ' 60
ok $? "pause: snap reached frame 6"
kill -STOP "${rcpid[1]}"
sleep 5
n1=$(grep -c '^frame [0-9]* latency [0-9.]* ms composite [0-9.]* ms out 1$' "$R/snap.log")
[ "$n1" -ge 5 ]
ok $? "pause: complete frames go on without rank 1 ($n1 in the first 5 s)"
sleep 25
kill -CONT "${rcpid[1]}"
nbefore=$(grep -c '^frame ' "$R/snap.log")
back=1
for ((i = 0; i < 200; i++)); do
    if tail -n +$((nbefore + 1)) "$R/snap.log" | grep '^frame ' | grep -v -e DEGRADED -e ' out ' | grep -q .; then
        back=0
        break
    fi
    sleep 0.05
done
kill -0 $snap_pid 2>/dev/null
ok $? "pause: the session survived the 30 s pause"
ok $back "pause: complete frames with both ranks within 10 s after SIGCONT ($(grep -m1 'back in the table' "$R/snap.log"))"
kill -TERM $snap_pid
wait $snap_pid
stop

stages_check_left faults "$T/" "^rtpara-$(id -u)-flt$$" "$T"
trap - EXIT
[ -n "${KEEP:-}" ] || rm -rf "$T"
exit $((tap_failed > 0))
