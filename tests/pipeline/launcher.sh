#!/usr/bin/env bash
# tests/pipeline/launcher.sh: scripts/rtpara's error handling and cleanup —
# nothing left behind after SIGTERM or SIGKILL of the launcher or when a
# stage dies unsupervised (--no-restart, exit status 2); clear errors for a
# missing volume, bad flags, ssh/slurm, and a stage that never says HELLO
# (handshake timeout naming it).
set -u
. "$(dirname "$0")/lib.sh"
T=$TMPB/launcher.$$
mkdir -p "$T"
loader=$(test_loader)
make_volume "$T/v.dat" 32 32 32
LARGS=(--loader "$loader" --raycaster fake-raycaster -i "$T/v.dat" -s 32x32x32 -w 64x64)
L() { "$LAUNCHER" "${LARGS[@]}" "$@"; }
# a raycaster that takes 50 ms per frame, so a long run costs little CPU
printf '#!/bin/sh\nexec "%s/fake-raycaster" "$@" --delay-ms 50\n' "$BIN" >"$T/slow-raycaster"
chmod +x "$T/slow-raycaster"

# --- bad input: clear message, non-zero exit, nothing started -------------
out=$("$LAUNCHER" -i "$T/nonexistent.dat" 2>&1); st=$?
[ $st -ne 0 ] && [[ $out == *"nonexistent.dat: no such file"* ]]
ok $? "missing volume: exit $st, '$out'"
out=$(L -t diagonal 2>&1); st=$?
[ $st -ne 0 ] && [[ $out == *"-t diagonal"* ]]; ok $? "bad -t: '$out'"
out=$(L -r 0 2>&1); st=$?
[ $st -ne 0 ] && [[ $out == *"-r 0"* ]]; ok $? "bad -r: '$out'"
out=$(SLURM_CONF=/dev/null L --launch slurm 2>&1); st=$?
[ $st -ne 0 ] && [[ $out == *"--launch slurm:"* ]]; ok $? "--launch slurm without a cluster fails clearly: '$out'"
out=$(L --launch ssh 2>&1); st=$?
[ $st -ne 0 ] && [[ $out == *"needs --hosts"* ]]; ok $? "--launch ssh without --hosts rejected: '$out'"
out=$(L --raycaster no-such-program 2>&1); st=$?
[ $st -ne 0 ] && [[ $out == *"no-such-program"* ]]; ok $? "unknown program: '$out'"
# rtp-snap's own flags: the message names the flag and the value, in both
# spellings
for a in "--frames 0" "--frames=0"; do
    out=$("$BIN/rtp-snap" $a 2>&1); st=$?
    [ $st -eq 2 ] && [[ $out == *"--frames 0: want 1..100000"* ]]
    ok $? "rtp-snap $a: exit $st, '$out'"
done

# --- a stage that never says HELLO: the handshake times out naming it -----
cat >"$T/mute-raycaster" <<'EOS'
#!/bin/sh
exec sleep 60
EOS
chmod +x "$T/mute-raycaster"
t0=$(date +%s)
out=$(L --run-dir "$T/run-mute" -r 2 --raycaster "$T/mute-raycaster" --grace 300 \
    -a --out "$T/o-mute" --timeout-ms 1500 2>&1); st=$?
t1=$(date +%s)
[ $st -ne 0 ] && [[ $out == *"raycaster rank 0 (no HELLO)"* ]] && [[ $out == *"raycaster rank 1 (no HELLO)"* ]]
ok $? "handshake timeout names the silent ranks (exit $st): $(echo "$out" | grep -m1 'not ready')"
[ $((t1 - t0)) -le 8 ]; ok $? "and does not hang ($((t1 - t0)) s)"
check_clean "$T/run-mute" "handshake timeout"

# --- a stage dies with --no-restart, or with status 2 (bad flags or input):
# the launcher stops the rest (restarts: tests/pipeline/supervise.sh) -------
out=$(L --run-dir "$T/run-die" -r 2 --no-restart --compositor /bin/false -a --out "$T/o-die" 2>&1); st=$?
[ $st -ne 0 ] && [[ $out == *"compositor"*"exited with status 1; stopping the pipeline"* ]]
ok $? "--no-restart: a dying stage stops the pipeline (exit $st): $(echo "$out" | grep -m1 exited)"
check_clean "$T/run-die" "dead stage"
printf '#!/bin/sh\necho "bad flag" >&2; exit 2\n' >"$T/exit2"
chmod +x "$T/exit2"
out=$(L --run-dir "$T/run-die2" -r 2 --compositor "$T/exit2" -a --out "$T/o-die2" 2>&1); st=$?
[ $st -ne 0 ] && [[ $out == *"compositor"*"exited with status 2 (bad flags or input); not restarting it"* ]]
ok $? "a stage exiting 2 is not restarted and stops the pipeline (exit $st): $(echo "$out" | grep -m1 exited)"
check_clean "$T/run-die2" "stage exiting 2"
# --- a stage that is a wrapper running the program as its child (not by
# exec): the end of the run stops the child too, not just the wrapper ----
printf '#!/bin/sh\n"%s/fake-raycaster" "$@" --delay-ms 20\n' "$BIN" >"$T/wrap-raycaster"
chmod +x "$T/wrap-raycaster"
# (into a file: a child left running would hold a $(...) pipe open)
L --run-dir "$T/run-wrap" -r 2 --raycaster "$T/wrap-raycaster" -a --out "$T/o-wrap" --frames 3 \
    >"$T/wrap.log" 2>&1
ok $? "a wrapper raycaster: the run ends with exit 0 ($(tail -1 "$T/wrap.log" | cut -c1-80))"
for ((i = 0; i < 40; i++)); do [ -z "$(procs_with "$T/run-wrap")" ] && break; sleep 0.05; done
check_clean "$T/run-wrap" "a wrapper raycaster"
procs_with "$T/run-wrap" | xargs -r kill -KILL 2>/dev/null
# flags the launcher checks itself
out=$(L --max-msg-mb 0 2>&1); st=$?
[ $st -eq 2 ] && [[ $out == *"--max-msg-mb 0: want 1..4096"* ]]; ok $? "bad --max-msg-mb: '$out'"
out=$(L --ready-timeout soon 2>&1); st=$?
[ $st -eq 2 ] && [[ $out == *"--ready-timeout soon: want 1..3600000"* ]]; ok $? "bad --ready-timeout: '$out'"

# --- SIGTERM and SIGKILL of the launcher mid-run ---------------------------
for sig in TERM INT KILL; do
    # job control on: a background job of a script would ignore SIGINT;
    # and when make check itself runs as such a job (nohup ... &), SIGINT
    # is ignored on entry, which no shell can undo: env resets it
    set -m
    env --default-signal=INT "$LAUNCHER" "${LARGS[@]}" --raycaster "$T/slow-raycaster" --run-dir "$T/run-$sig" -r 2 \
        -a --out "$T/o-$sig" --frames 2000 -v >"$T/$sig.log" 2>&1 &
    lp=$!
    set +m
    for ((i = 0; i < 200; i++)); do
        grep -q '^frame 3 ' "$T/$sig.log" 2>/dev/null && break
        sleep 0.05
    done
    grep -q '^frame 3 ' "$T/$sig.log"; ok $? "SIG$sig: pipeline running before the signal"
    seg=
    [ "$loader" = rtp-loader ] && seg=$(ls /dev/shm | grep -c "^rtpara-$(id -u)-run-$lp$")
    t0=$(date +%s%3N)
    kill -$sig $lp
    wait $lp 2>/dev/null
    # after SIGKILL the stages get SIGTERM (parent death) and the watchdog
    # removes the run directory after the grace period
    for ((i = 0; i < 100; i++)); do
        [ -z "$(procs_with "$T/run-$sig")" ] && [ ! -e "$T/run-$sig" ] && break
        sleep 0.05
    done
    t1=$(date +%s%3N)
    [ $((t1 - t0)) -lt 5000 ]; ok $? "SIG$sig: everything stopped $((t1 - t0)) ms after the signal"
    [ -z "$seg" ] || { [ "$seg" -eq 1 ]; ok $? "SIG$sig: the loader's segment existed while running"; }
    check_clean "$T/run-$sig" "SIG$sig of the launcher" "$lp"
done

# --- the stages' environment: glibc's malloc madvises transparent huge
# pages (glibc.malloc.hugetlb=1 added to GLIBC_TUNABLES), not with
# RTP_HUGETLB=0; a raycaster that records what it was given -------------
printf '#!/bin/sh\nprintf "%%s\\n" "${GLIBC_TUNABLES-unset}" >>"%s/tun.$RTP_TUN_RUN"\nexec "%s/fake-raycaster" "$@"\n' \
    "$T" "$BIN" >"$T/tun-raycaster"
chmod +x "$T/tun-raycaster"
tun() { # name [env...]: one 1-frame run, then the raycaster's GLIBC_TUNABLES
    local name=$1
    shift
    env "$@" RTP_TUN_RUN="$name" "$LAUNCHER" "${LARGS[@]}" --raycaster "$T/tun-raycaster" \
        --run-dir "$T/run-tun-$name" -r 1 -a --out "$T/o-tun-$name" --frames 1 >/dev/null 2>&1
    ok $? "GLIBC_TUNABLES ($name): the launcher exits 0"
    got=$(head -1 "$T/tun.$name" 2>/dev/null)
}
tun plain -u GLIBC_TUNABLES
[ "$got" = glibc.malloc.hugetlb=1 ]
ok $? "the launcher gives the stages GLIBC_TUNABLES=glibc.malloc.hugetlb=1 ($got)"
tun added GLIBC_TUNABLES=glibc.malloc.check=0
[ "$got" = glibc.malloc.check=0:glibc.malloc.hugetlb=1 ]
ok $? "... added to the user's tunables ($got)"
tun own GLIBC_TUNABLES=glibc.malloc.hugetlb=0
[ "$got" = glibc.malloc.hugetlb=0 ]
ok $? "... and not over the user's own hugetlb ($got)"
tun off -u GLIBC_TUNABLES RTP_HUGETLB=0
[ "$got" = unset ]
ok $? "RTP_HUGETLB=0: the environment as it was ($got)"
[ -n "${KEEP:-}" ] || rm -rf "$T"
