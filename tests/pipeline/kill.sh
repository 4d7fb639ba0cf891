#!/usr/bin/env bash
# tests/pipeline/kill.sh: a raycaster SIGKILLed mid-run gives degraded
# frames naming it within twice the median frame time, and full frames
# again once it is restarted. The stages are started by hand (the launcher
# stops the whole pipeline when a stage dies, by design).
set -u
. "$(dirname "$0")/lib.sh"
T=$TMPB/kill.$$
mkdir -p "$T/run"
chmod 700 "$T/run"
ep() { echo "ipc://$T/run/$1"; }
pids=()
cleanup() {
    local p
    for p in "${pids[@]}" ${rc1:-}; do kill -TERM "$p" 2>/dev/null; done
    for p in "${pids[@]}" ${rc1:-}; do wait "$p" 2>/dev/null; done
}
trap cleanup EXIT
delay=150
"$BIN/fake-loader" --bind "$(ep loader)" --ctl "$(ep ctl)" --sizes 64x64x64 &
pids+=($!)
"$BIN/rtp-compositor" --framereq "$(ep pub)" --bind "$(ep framelet)" \
    --frame "$(ep frames)" --ctl "$(ep ctl)" 2>"$T/comp.log" &
pids+=($!)
start_rc() {
    "$BIN/fake-raycaster" --rank "$1" --framereq "$(ep pub)" --framelet "$(ep framelet)" \
        --ctl "$(ep ctl)" --delay-ms $delay &
}
start_rc 0; pids+=($!)
start_rc 1; rc1=$!
"$BIN/rtp-snap" --pub "$(ep pub)" --frame-ep "$(ep frames)" --ctl "$(ep ctl)" \
    --loader "$(ep loader)" --raycasters 2 --size 64x64 --frames 70 \
    --out "$T/out" --timeout-ms 20000 -v >"$T/snap.log" 2>&1 &
snap=$!
pids+=($snap)
now_ms() { date +%s%3N; }
wait_line() { # pattern timeout_s -> 0 when the snap log has a line matching
    local i
    for ((i = 0; i < $2 * 20; i++)); do
        grep -q -E "$1" "$T/snap.log" 2>/dev/null && return 0
        kill -0 $snap 2>/dev/null || { grep -q -E "$1" "$T/snap.log"; return; }
        sleep 0.05
    done
    return 1
}
wait_line '^frame 12 ' 30
check $? "snap reached frame 12 with both raycasters"
t_kill=$(now_ms)
kill -KILL $rc1
wait $rc1 2>/dev/null
n_before=$(grep -c '^frame ' "$T/snap.log")
wait_line 'DEGRADED missing 1$' 10
check $? "after SIGKILL of rank 1 a degraded frame names rank 1"
t_deg=$(now_ms)
med=$(head -13 "$T/snap.log" | grep '^frame' | tail -10 | awk '{print $4}' | sort -n | awk '{a[NR]=$1} END{print a[int((NR+1)/2)]}')
lag=$((t_deg - t_kill))
lim=$(awk -v m="$med" 'BEGIN{printf "%d", 2 * m + 100}')
[ "$lag" -le "$lim" ]
check $? "the degraded frame came ${lag} ms after the kill (median frame ${med} ms; limit 2x median + 100 ms poll slack = $lim ms)"
sleep 1
start_rc 1; rc1=$!
n_restart=$(grep -c '^frame ' "$T/snap.log")
ok_again=1
for ((i = 0; i < 100; i++)); do
    if tail -n +$((n_restart + 1)) "$T/snap.log" | grep '^frame ' | grep -v DEGRADED | grep -q .; then
        ok_again=0; break
    fi
    kill -0 $snap 2>/dev/null || break
    sleep 0.1
done
check $ok_again "full frames again after rank 1 is restarted"
wait $snap
st=$?
check $st "rtp-snap finished the orbit (exit $st: $(tail -1 "$T/snap.log"))"
deg=$(awk -F'\t' 'NR > 1 && $NF == "1"' "$T/out/stats.tsv" | wc -l)
full=$(awk -F'\t' 'NR > 1 && $NF == "-"' "$T/out/stats.tsv" | wc -l)
[ "$deg" -ge 1 ] && [ "$full" -ge 20 ] && [ $((deg + full)) -eq 70 ]
check $? "stats.tsv: $deg frames missing rank 1, $full complete, 70 in all"
cleanup
pids=() rc1=
trap - EXIT
left=$(procs_with "$T/run")
[ -z "$left" ]; check $? "no stage left running (${left:-none})"
[ -n "${KEEP:-}" ] || rm -rf "$T"
