# tests/pipeline/lib.sh: helpers shared by the pipeline test scripts
# (test volumes, leftover checks); the TAP lines come from tests/lib/tap.sh.
# shellcheck source=tests/lib/tap.sh
. "$(dirname "${BASH_SOURCE[0]}")/../lib/tap.sh"
# shellcheck source=tests/lib/stages.sh
. "$(dirname "${BASH_SOURCE[0]}")/../lib/stages.sh"
ROOT=${RTP_ROOT:?run through make check}
BIN=${RTP_BIN:?}
TMPB=${RTP_TMP:?}
LAUNCHER=$ROOT/scripts/rtpara
# A seed-raw 8-bit volume of sizes X Y Z (random voxels: the fake raycaster
# draws spheres, the loader only has to serve something).
make_volume() { # path x y z
    local p=$1 x=$2 y=$3 z=$4
    printf "\\x$(printf %02x $((x & 255)))\\x$(printf %02x $((x >> 8)))\\x$(printf %02x $((y & 255)))\\x$(printf %02x $((y >> 8)))\\x$(printf %02x $((z & 255)))\\x$(printf %02x $((z >> 8)))\\x08" >"$p"
    head -c $((x * y * z)) /dev/urandom >>"$p"
}
# The loader for tests: the real one when built, else the fake.
test_loader() {
    if [ -x "$BIN/rtp-loader" ]; then echo rtp-loader; else echo fake-loader; fi
}
# Prints the pids of processes whose command line mentions $1.
procs_with() { stages_procs "$1"; }
# Nothing left: no process mentions dir, dir is gone, no segment of session.
check_clean() { # dir what
    local dir=$1 what=$2 left
    left=$(procs_with "$dir")
    [ -z "$left" ]; ok $? "$what: no process left (${left:-none})"
    [ ! -e "$dir" ]; ok $? "$what: run directory $dir removed"
    local segs
    segs=$(ls /dev/shm 2>/dev/null | grep -c "^rtpara-$(id -u)-run-${3:-none}$")
    [ "$segs" -eq 0 ]; ok $? "$what: no shared-memory segment left"
}
