#!/usr/bin/env bash
# tests/loader/hostile.sh: rtp-loader against hostile inputs (issue 13) — a
# FIFO, a device, a directory are refused by kind at once (a FIFO blocked
# open() forever, deaf to SIGTERM); an unreadable file says "permission
# denied" (run as nobody, since root reads anything); an NRRD header of
# 200 000 key/value lines is refused at once (Teem took ~75 s on it); and a
# loader stopped by SIGTERM while it loads exits at once, leaving nothing.
set -u
# shellcheck source=tests/lib/tap.sh
. "$(dirname "$0")/../lib/tap.sh"
# shellcheck source=tests/lib/stages.sh
. "$(dirname "$0")/../lib/stages.sh"
T=$RTP_TMP/loader-hostile.$$; mkdir -p "$T"
L=$RTP_BIN/rtp-loader
P=
stages_trap "$T"
trap 'stages_on_exit; [ -n "$P" ] && rm -rf "$P"' EXIT

# refused CASE FILE PATTERN [loader args...]: exits 1 within 5 s, saying PATTERN
refused() {
    local what=$1 f=$2 pat=$3; shift 3
    local out rc
    out=$(timeout -k 1 5 "$L" "$@" "$f" 2>&1); rc=$?
    [ $rc -eq 1 ] && grep -q -- "$pat" <<<"$out" && grep -qF -- "$f" <<<"$out" ||
        echo "# rc $rc: $out"
    [ $rc -eq 1 ] && grep -q -- "$pat" <<<"$out" && grep -qF -- "$f" <<<"$out"
    ok $? "$what: exit 1 at once naming the file: $pat"
}

mkfifo "$T/in.nii"
refused "FIFO input (--info)" "$T/in.nii" "is a FIFO, not a regular file" --info
refused "FIFO input (serving)" "$T/in.nii" "is a FIFO" --bind "ipc://$T/l1" --session "hf$$"
refused "character device input" /dev/zero "is a character device" --info
mkdir "$T/dir.nrrd"
refused "directory input" "$T/dir.nrrd" "is a directory" --info
printf 'NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\ndata file: in.raw\n' \
    >"$T/det.nhdr"
mkfifo "$T/in.raw"
refused "NRRD detached data file that is a FIFO" "$T/det.nhdr" "data file .*in.raw: is a FIFO" --info

# a NIfTI-1 pair whose .img is a FIFO
{ printf '\x5c\x01\x00\x00'; head -c 36 /dev/zero
  printf '\x03\x00\x04\x00\x04\x00\x04\x00\x01\x00\x01\x00\x01\x00\x01\x00'
  head -c 14 /dev/zero; printf '\x02\x00\x08\x00'; head -c 270 /dev/zero; printf 'ni1\x00'
} >"$T/pair.hdr"
mkfifo "$T/pair.img"
refused "NIfTI .hdr whose .img is a FIFO" "$T/pair.hdr" "image file .*pair.img: is a FIFO" --info

# 200 000 key/value lines: refused before Teem sees them
{
    printf 'NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n'
    seq -f 'k%g:=v' 1 200000
    printf '\n'
    head -c 8 /dev/zero
} >"$T/keys.nrrd"
t0=$(date +%s%N)
refused "NRRD with 200000 key/value lines" "$T/keys.nrrd" "more than 4096 lines" --info
ms=$((($(date +%s%N) - t0) / 1000000))
[ $ms -lt 2000 ]; ok $? "... refused in $ms ms (Teem parsed it in ~75 s)"
{
    printf 'NRRD0004\ntype: uchar\ndimension: 3\nsizes: 18446744073709551617 2 2\n'
    printf 'encoding: raw\n\n'
} >"$T/huge.nrrd"
refused "NRRD size 2^64+1" "$T/huge.nrrd" "size 18446744073709551617 is outside 1..16384" --info

# permission denied, as nobody (root reads a mode-0 file)
if [ "$(id -u)" -eq 0 ] && command -v setpriv >/dev/null; then
    P=$(mktemp -d /tmp/rtp-ldperm.XXXXXX) && chmod 755 "$P"
    head -c 352 /dev/zero >"$P/locked.nii" && chmod 000 "$P/locked.nii"
    out=$(timeout -k 1 5 setpriv --reuid=65534 --regid=65534 --clear-groups "$L" --info \
        "$P/locked.nii" 2>&1); rc=$?
    [ $rc -eq 1 ] && grep -q "locked.nii: cannot open: permission denied" <<<"$out" &&
        ! grep -q "NIfTI" <<<"$out"
    ok $? "unreadable file (as nobody): 'permission denied', not 'not a NIfTI header' ($out)"
elif [ "$(id -u)" -ne 0 ]; then
    head -c 352 /dev/zero >"$T/locked.nii" && chmod 000 "$T/locked.nii"
    refused "unreadable file" "$T/locked.nii" "cannot open: permission denied" --info
else
    skip "permission denied: root without setpriv cannot drop to nobody"
fi

# SIGTERM while loading (the test-only delay holds the load): exits at once,
# unlinking its segment
printf '\x20\x00\x20\x00\x20\x00\x08' >"$T/v.dat"
head -c $((32 * 32 * 32)) /dev/urandom >>"$T/v.dat"
sess=hs$$
seg=/dev/shm/rtpara-$(id -u)-$sess
"$L" --session "$sess" --bind "ipc://$T/l2" --test-delay-ms 20000 "$T/v.dat" 2>"$T/term.log" &
lp=$!
pids+=("$lp")
for _ in $(seq 100); do [ -e "$seg" ] && break; sleep 0.05; done
[ -e "$seg" ]; ok $? "a loading loader holds its segment $seg"
t0=$(date +%s%N)
kill -TERM "$lp"
wait "$lp"; rc=$?
ms=$((($(date +%s%N) - t0) / 1000000))
[ $rc -eq 1 ] && [ $ms -lt 2000 ] && grep -q "interrupted while loading" "$T/term.log"
ok $? "SIGTERM while loading: exit 1 in $ms ms, 'interrupted while loading'"
[ ! -e "$seg" ]; ok $? "... and its segment is gone"
[ ! -e "$T/l2" ]; ok $? "... and its socket file is gone"
stages_check_left "loader hostile" "$T/" "^rtpara-$(id -u)-hs$$" "$T"
exit $((tap_failed > 0))
