#!/usr/bin/env bash
# rtp-loader's command line: --help lists every flag, wrong flags exit 2
# with a clear message, --info prints the key: value lines, bad files exit
# 1 naming the file, and the progress bar appears only when asked or on a tty.
set -u
# shellcheck source=tests/lib/tap.sh
. "$(dirname "$0")/../lib/tap.sh"
T=$RTP_TMP/loader-cli.$$; mkdir -p "$T"
L=$RTP_BIN/rtp-loader
trap 'rm -rf "$T"' EXIT

help=$("$L" --help); rc=$?
miss=
for f in --format --signed --raw-sizes --type --endian --skip --spacing -q --window \
         -s --session --bind --ctl --info --load-only --progress --test-delay-ms --series --help; do
    grep -q -- "$f" <<<"$help" || miss="$miss $f"
done
[ $rc -eq 0 ] && [ -z "$miss" ]; ok $? "--help exits 0 and lists every flag${miss:+ (missing:$miss)}"

expect2() { # args... ; message pattern is the last argument
    local pat=${!#}; local out; out=$("$L" "${@:1:$#-1}" 2>&1); local rc=$?
    [ $rc -eq 2 ] && grep -q -- "$pat" <<<"$out" || { echo "# rc $rc: $out"; return 1; }
}
expect2 --bogus x.raw "unknown option '--bogus'"; ok $? "unknown flag: exit 2 naming it"
expect2 -q maybe x.raw "-q 'maybe'"; ok $? "-q maybe: exit 2 naming the value"
expect2 --type u12 x.raw "--type 'u12'"; ok $? "--type u12: exit 2"
expect2 --window 5,1 x.raw "--window '5,1'"; ok $? "--window 5,1: exit 2"
expect2 --session a/b x.raw "--session 'a/b'"; ok $? "--session with a slash: exit 2"
expect2 --info "exactly one volume FILE"; ok $? "no file: exit 2"
expect2 --format raw --info x.raw "needs --raw-sizes"; ok $? "--format raw without sizes: exit 2"
expect2 x.raw "give --bind"; ok $? "nothing to do: exit 2"
expect2 x.raw --bind "--bind needs a value"; ok $? "--bind without a value: exit 2"

# a 32x16x8 u16 seed volume: value = index
python3 - "$T/v.raw" <<'PY'
import struct, sys
X, Y, Z = 32, 16, 8
with open(sys.argv[1], 'wb') as f:
    f.write(struct.pack('<HHHB', X, Y, Z, 16))
    f.write(struct.pack('<%dH' % (X*Y*Z), *[i * 3 + 5 for i in range(X*Y*Z)]))
PY
out=$("$L" --info --spacing 0.5,1,2 "$T/v.raw"); rc=$?
grep -qx 'format: seed-raw' <<<"$out" && grep -qx 'sizes: 32 16 8' <<<"$out" &&
grep -qx 'type: u16' <<<"$out" && grep -qx 'spacing: 0.5 1 2' <<<"$out" &&
grep -qx "range: 5 $((4095 * 3 + 5))" <<<"$out"
ok $(( rc | $? )) "--info: format, sizes, type, spacing, range"
head -c 1000 "$T/v.raw" >"$T/cut.raw"
err=$("$L" --info "$T/cut.raw" 2>&1); rc=$?
[ $rc -eq 1 ] && grep -q "$T/cut.raw: sizes 32x16x8 of u16 need 8.0 KiB but the file holds" <<<"$err"
ok $? "truncated file: exit 1, message names file, sizes and bytes"
out=$("$L" --info --raw-sizes 32x16x16 --type u8 --skip 7 "$T/v.raw"); rc=$?
grep -qx 'format: raw' <<<"$out" && grep -qx 'sizes: 32 16 16' <<<"$out"
ok $(( rc | $? )) "--raw-sizes with --skip reads the file as plain raw"
err=$("$L" --load-only --progress true --session cli$$ "$T/v.raw" 2>&1 >/dev/null)
grep -q 'loading .*100%' <<<"$err"; ok $? "--progress true draws the bar"
err=$("$L" --load-only --session cli$$ "$T/v.raw" 2>&1 >/dev/null)
! grep -q 'loading .*%' <<<"$err"; ok $? "no bar when stderr is not a terminal"
[ ! -e "/dev/shm/rtpara-$(id -u)-cli$$" ]; ok $? "--load-only leaves no segment"
