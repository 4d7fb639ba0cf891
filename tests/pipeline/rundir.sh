#!/usr/bin/env bash
# tests/pipeline/rundir.sh: where scripts/rtpara makes its run directory —
# a symlink or another user's directory planted at the per-user path
# ($TMPDIR/rtpara-$UID) is neither followed nor chmod'ed and the run still
# works in a fresh directory; a 0755 directory of ours is not chmod'ed;
# $XDG_RUNTIME_DIR is used when it is ours and private, not when it is a
# link. TMPDIR points at a sticky 1777 folder of the test, like /tmp.
set -u
. "$(dirname "$0")/lib.sh"
T=$TMPB/rundir.$$
mkdir -p "$T"
uid=$(id -u)
loader=$(test_loader)
make_volume "$T/v.dat" 32 32 32
mkdir -m 1777 "$T/tmp"
chmod 1777 "$T/tmp"
P=$T/tmp/rtpara-$uid

# run NAME [env...]: a 2-frame run with the fake raycasters, -v; its run
# directory (from the "run directory" line) in rd
run() {
    local name=$1; shift
    env -u XDG_RUNTIME_DIR TMPDIR="$T/tmp" "$@" "$LAUNCHER" --loader "$loader" \
        --raycaster fake-raycaster -i "$T/v.dat" -s 32x32x32 -w 64x64 -v \
        -a --out "$T/o-$name" --frames 2 >"$T/$name.log" 2>&1
    st=$?
    rd=$(sed -n 's/^rtpara: run directory //p' "$T/$name.log" | head -1)
    ok $st "$name: the run works (exit $st; run directory ${rd:-none})"
    [ -s "$T/o-$name/frame-0001.png" ]; ok $? "$name: frames written"
    check_clean "${rd:-$T/none}" "$name"
}
state() { stat -c '%F %U %a' -- "$1" 2>&1; } # lstat: type, owner, mode

# --- a clean start: the per-user directory made 0700 ------------------------
run fresh
[ "$(state "$P")" = "directory $(id -un) 700" ]; ok $? "fresh: $P made ($(state "$P"))"
[[ $rd == "$P"/run-* ]]; ok $? "fresh: the run directory was inside it ($rd)"
rm -rf "$P"

# --- a symlink planted there, to a directory of someone else -----------------
mkdir -m 0755 "$T/victim"
owner=$(id -un)
if [ "$uid" -eq 0 ] && id nobody >/dev/null 2>&1; then
    chown nobody "$T/victim" && owner=nobody
fi
ln -s "$T/victim" "$P"
before=$(state "$T/victim")
run symlink
[ -L "$P" ] && [ "$(readlink "$P")" = "$T/victim" ]; ok $? "symlink: the link is left as it was"
[ "$(state "$T/victim")" = "$before" ] && [ "$before" = "directory $owner 755" ]
ok $? "symlink: its target is not chmod'ed ($(state "$T/victim"), was $before)"
[ -z "$(ls -A "$T/victim")" ]; ok $? "symlink: nothing was made in its target ($(ls -A "$T/victim" | head -3))"
[[ $rd == "$T/tmp/rtpara-$uid."* ]]; ok $? "symlink: the run used a fresh directory ($rd)"
grep -q "rtpara: $P is not a 0700 directory of yours (symbolic link" "$T/symlink.log"
ok $? "symlink: a message names the path: $(grep -m1 'not a 0700' "$T/symlink.log")"
left=$(ls -A "$T/tmp" | grep -v "^rtpara-$uid$")
[ -z "$left" ]; ok $? "symlink: the fresh directory is gone afterwards (${left:-nothing left})"
rm -f "$P"

# --- another user's directory there -----------------------------------------
if [ "$owner" = nobody ]; then
    mkdir -m 0700 "$P" && chown nobody "$P"
    run foreign
    [ "$(state "$P")" = "directory nobody 700" ]; ok $? "foreign: left as it was ($(state "$P"))"
    [ -z "$(ls -A "$P")" ]; ok $? "foreign: nothing made in it"
    [[ $rd == "$T/tmp/rtpara-$uid."* ]]; ok $? "foreign: the run used a fresh directory ($rd)"
    rm -rf "$P"
else
    skip "foreign: chown to nobody needs root"
fi

# --- our own directory, but 0755: not chmod'ed, not used ---------------------
mkdir -m 0755 "$P"
run loose
[ "$(state "$P")" = "directory $(id -un) 755" ]; ok $? "loose: not chmod'ed ($(state "$P"))"
[[ $rd == "$T/tmp/rtpara-$uid."* ]]; ok $? "loose: the run used a fresh directory ($rd)"
rm -rf "$P"

# --- $XDG_RUNTIME_DIR: used when ours and private, not when a link -----------
mkdir -m 0700 "$T/xdg"
run xdg XDG_RUNTIME_DIR="$T/xdg"
[[ $rd == "$T/xdg/rtpara/run-"* ]]; ok $? "xdg: the run directory was in \$XDG_RUNTIME_DIR/rtpara ($rd)"
[ ! -e "$P" ]; ok $? "xdg: $P not made"
ln -s "$T/xdg" "$T/xdg-link"
run xdglink XDG_RUNTIME_DIR="$T/xdg-link"
[[ $rd == "$P"/run-* ]]; ok $? "xdglink: a linked \$XDG_RUNTIME_DIR is not used ($rd)"
[ -n "${KEEP:-}" ] || rm -rf "$T"
