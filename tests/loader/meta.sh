#!/usr/bin/env bash
# tests/loader/meta.sh: MetaImage through rtp-loader and the launcher —
# rtp-phantom's .mha, compressed .mha, .mhd + raw and .mhd LIST of the same
# head say what its NRRD says in --info, a MET_INT file gets a note, and the
# .mha renders the same picture as the NRRD (real raycaster, where built).
set -u
. "$(dirname "$0")/../pipeline/lib.sh"
T=$TMPB/meta.$$
mkdir -p "$T"
ph() { "$BIN/rtp-phantom" --kind head --sizes 64x48x40 --spacing 1,1,1.5 --type i16 --quiet "$@"; }
info() { "$BIN/rtp-loader" --info "$1" 2>"$T/info.err" | grep -v -e '^file:' -e '^format:'; }
check "rtp-phantom writes the NRRD" ph --out "$T/ph.nrrd"
info "$T/ph.nrrd" >"$T/ph.info"
for f in "ph.mha" "phz.mha --gzip" "ph.mhd" "phl.mhd --list"; do
    set -- $f
    name=$1; shift
    check "rtp-phantom writes $name${*:+ $*}" ph "$@" --out "$T/$name"
    out=$(diff "$T/ph.info" <(info "$T/$name") 2>&1)
    ok $? "$name${*:+ $*}: --info = the NRRD's (sizes, type, spacing, range, bytes)${out:+: $out}"
done
"$BIN/rtp-loader" --info "$T/phz.mha" | grep -qx 'format: metaimage'
ok $? "--info says format: metaimage"
[ "$(ls "$T" | grep -c '^phl\.[0-9]*\.raw$')" -eq 40 ]
ok $? "--list wrote 40 slice files"
# MET_INT: converted to i16 with a note on stderr
{ printf 'NDims = 3\nDimSize = 2 2 2\nElementType = MET_INT\nBinaryData = True\n'
  printf 'ElementDataFile = LOCAL\n'
  printf '\x01\x00\x00\x00\xff\xff\xff\xff\x02\x00\x00\x00\x03\x00\x00\x00'
  printf '\x04\x00\x00\x00\x05\x00\x00\x00\x06\x00\x00\x00\x07\x00\x00\x00'; } >"$T/int.mha"
out=$("$BIN/rtp-loader" --info "$T/int.mha" 2>&1)
case $out in
*"note: "*"MET_INT converted to i16"*"type: i16"*) pass "MET_INT: --info notes the conversion to i16" ;;
*) fail "MET_INT: --info notes the conversion to i16: $out" ;;
esac
grep -q '^range: -1 7$' <<<"$out"; ok $? "MET_INT: range -1 7 after conversion"
# a hostile detached name: refused by name, nothing outside the folder read
sed 's/^ElementDataFile = .*/ElementDataFile = \/etc\/passwd/' "$T/ph.mhd" >"$T/abs.mhd"
out=$("$BIN/rtp-loader" --info "$T/abs.mhd" 2>&1)
st=$?
[ $st -ne 0 ] && grep -q "ElementDataFile '/etc/passwd' is absolute" <<<"$out"
ok $? "absolute ElementDataFile refused (exit $st): ${out##*: }"

# --- the same picture through the launcher ----------------------------------
if [ -x "$BIN/rtp-raycaster" ] && [ -x "$BIN/rtp-snap" ]; then
    snap() { # name volume
        "$LAUNCHER" --run-dir "$T/run-$1" --loader rtp-loader --raycaster osmesa -r 1 -t screen \
            -s 64x48x40 -i "$2" -w 128x128 -a --out "$T/$1" --frames 2 --timeout-ms 60000 \
            --deadline-ms 20000 >"$T/$1.log" 2>&1
        ok $? "$1: launcher exits 0 ($(tail -1 "$T/$1.log"))"
        check_clean "$T/run-$1" "$1"
    }
    snap nrrd "$T/ph.nrrd"
    snap mha "$T/phz.mha"
    pfm=$T/nrrd/frame-0000.pfm
    hits=$(od -A n -t f4 -v -j "$(head -3 "$pfm" | wc -c)" "$pfm" | tr -s ' ' '\n' | grep -c -v -e '^$' -e inf)
    [ "$hits" -gt 1000 ]
    ok $? "the NRRD's picture shows the head ($hits pixels of 16384 hit): the comparison can fail"
    for f in 0000 0001; do
        out=$("$BIN/imgcmp" --tol 0 --frac 1 "$T/nrrd/frame-$f.png" "$T/mha/frame-$f.png")
        ok $? "compressed .mha frame $f = the NRRD's, pixel for pixel: $out"
    done
else
    skip "rtp-raycaster or rtp-snap not built: no picture comparison"
fi
rm -rf "$T"
exit $((tap_failed > 0))
