#!/usr/bin/env bash
# tests/loader/dicom.sh: DICOM series through rtp-loader, each case with known
# truth (the NRRD of the same phantom): a folder, one file of it, a multi-frame
# file and compressed syntaxes give the same voxels, spacing and served bytes;
# shuffled file names and InstanceNumber out of order change nothing; a second
# series, a missing slice, a truncated slice, a tilted series, mixed sizes or
# orientations, uneven spacing and RGB are refused by name; RescaleSlope/Intercept, PixelRepresentation and BitsStored
# are honoured; a non-DICOM file is noted and ignored; --info names series,
# modality, transfer_syntax and slices and never the patient.
set -u
# shellcheck source=tests/lib/tap.sh
. "$(dirname "$0")/../lib/tap.sh"
T=$RTP_TMP/loader-dicom.$$; mkdir -p "$T"
L=$RTP_BIN/rtp-loader P=$RTP_BIN/rtp-phantom C=$RTP_BIN/loader-volcmp
trap 'rm -rf "$T"' EXIT
ph() { "$P" --kind head --sizes 48x40x24 --type i16 --spacing 0.7,0.8,1.5 --quiet "$@"; }
ph --out "$T/truth.nrrd"
ph --out "$T/s/"; ok $? "rtp-phantom writes a DICOM series (24 slice files)"
[ "$(ls "$T/s" | wc -l)" -eq 24 ]; ok $? "one file per slice"

same() { local out; out=$("$C" "$1" "$T/truth.nrrd" 2>/dev/null); [ "$out" = same ] || { echo "# $out"; return 1; }; }
same "$T/s"; ok $? "folder: same voxels, spacing and served bytes as the NRRD"
same "$T/s/IM0007.dcm"; ok $? "one file of the series reads the whole series"
(cd "$T/s" && "$L" --info IM0007.dcm) | grep -qx 'slices: 24'
ok $? "one file given without a folder (IM0007.dcm in the current folder)"
info=$("$L" --info "$T/s" 2>"$T/err"); rc=$?
nrrd=$("$L" --info "$T/truth.nrrd")
keys() { grep -E '^(sizes|type|spacing|range|voxels|bytes):' <<<"$1"; }
[ $rc -eq 0 ] && [ "$(keys "$info")" = "$(keys "$nrrd")" ]
ok $? "--info: sizes, type, spacing, range as the NRRD's"
grep -qx 'format: dicom' <<<"$info" && grep -qx 'modality: CT' <<<"$info" &&
grep -qx 'slices: 24' <<<"$info" && grep -q '^series: [0-9.]*$' <<<"$info" &&
grep -q '^transfer_syntax: 1.2.840.10008.1.2.1 (Explicit VR Little Endian)' <<<"$info"
ok $? "--info: format, series, modality, transfer_syntax, slices"
! grep -qi 'RTPARA^PHANTOM\|RTP-PHANTOM-0001\|19700101\|patient' <<<"$info$(cat "$T/err")"
ok $? "--info prints no patient name, id or birth date"

for syn in rle jpeg-lossless; do
    ph --out "$T/$syn/" --dicom-syntax "$syn"
    same "$T/$syn"; ok $? "$syn: same voxels as the NRRD"
done
"$L" --info "$T/rle" | grep -q '^transfer_syntax: 1.2.840.10008.1.2.5 (RLE Lossless)'
ok $? "--info names the compressed transfer syntax"
# a transfer syntax GDCM does not know, and one whose codec fails on the
# data (the JPEG-lossless files relabelled in place, same UID length)
relabel() { # DIR FROM TO
    python3 - "$@" <<'PY'
import glob, sys
for f in glob.glob(sys.argv[1] + '/*.dcm'):
    b = open(f, 'rb').read()
    open(f, 'wb').write(b.replace(sys.argv[2].encode(), sys.argv[3].encode()))
PY
}
cp -r "$T/jpeg-lossless" "$T/tsu"; relabel "$T/tsu" 1.2.840.10008.1.2.4.70 1.2.840.10008.1.2.4.99
err=$("$L" --info "$T/tsu" 2>&1)
[ $? -eq 1 ] && grep -q 'GDCM cannot parse this DICOM file (transfer syntax 1.2.840.10008.1.2.4.99 (unknown to this GDCM))' <<<"$err"
ok $? "an unknown transfer syntax: refused naming it${err:+ ($(tail -1 <<<"$err"))}"
cp -r "$T/jpeg-lossless" "$T/tsj"; relabel "$T/tsj" 1.2.840.10008.1.2.4.70 1.2.840.10008.1.2.4.91
err=$("$L" --info "$T/tsj" 2>&1)
[ $? -eq 1 ] && grep -q 'cannot decode its pixel data (transfer syntax 1.2.840.10008.1.2.4.91 (JPEG 2000' <<<"$err"
ok $? "pixel data the syntax's codec cannot decode: refused naming the syntax${err:+ ($(tail -1 <<<"$err"))}"
ph --out "$T/multi.dcm"
same "$T/multi.dcm"; ok $? "one multi-frame file: same voxels and spacing"

# stored values: signed with RescaleIntercept -1024 (CT's usual), 12 of 16
# bits with junk above them, a non-integer slope (f32 out)
ph --out "$T/hu/" --dicom-rescale 1,-1024
same "$T/hu"; ok $? "PixelRepresentation 1, RescaleIntercept -1024: the same i16 values"
ph --out "$T/b12/" --dicom-rescale 1,1000 --dicom-bits12
same "$T/b12"; ok $? "BitsStored 12 (junk in the high bits, sign-extended): the same values"
ph --out "$T/b12j/" --dicom-rescale 1,1000 --dicom-bits12 --dicom-syntax jpeg-lossless
same "$T/b12j"; ok $? "BitsStored 12 through JPEG lossless: the same values"
ph --out "$T/half/" --dicom-rescale 0.5,0
out=$("$C" --values "$T/half" "$T/truth.nrrd" 2>/dev/null)
[ "$out" = same ] && "$L" --info "$T/half" | grep -qx 'type: f32'
ok $? "RescaleSlope 0.5: f32 with the same data values${out:+ ($out)}"

# shuffled names: slices are ordered by position, never by name
mkdir "$T/shuf"; i=0
for f in $(ls "$T/s" | sort -R --random-source=<(yes)); do cp "$T/s/$f" "$T/shuf/x$((i++ * 7919 % 1000)).dcm"; done
same "$T/shuf"; ok $? "shuffled file names: same volume"
ph --out "$T/rev/" --dicom-reverse
same "$T/rev"; ok $? "InstanceNumber in the wrong order: same volume"

# a non-DICOM file beside the slices: a note, then the same volume
cp -r "$T/s" "$T/junk"; echo "not an image" >"$T/junk/README.txt"
out=$("$L" --info "$T/junk" 2>&1 >/dev/null); rc=$?
[ $rc -eq 0 ] && grep -q 'note: .*/junk: ignored 1 file that is no DICOM image (README.txt)' <<<"$out"
ok $? "a non-DICOM file is ignored with a note naming it"
same "$T/junk"; ok $? "... and the volume is the same"

# two series in one folder: listed, refused, then picked with --series
cp -r "$T/s" "$T/two"; ph --sizes 48x40x10 --out "$T/two/" --dicom-prefix B --dicom-description other
err=$("$L" --info "$T/two" 2>&1); rc=$?
[ $rc -eq 2 ] && grep -q 'holds 2 series: pick one with --series UID' <<<"$err" &&
[ "$(grep -c "series .* 'other' CT, 10 files, 48x40" <<<"$err")" -eq 1 ] &&
[ "$(grep -c "series .* 'rtp-phantom' CT, 24 files, 48x40" <<<"$err")" -eq 1 ]
ok $? "two series: refused, both listed (UID, description, slices, sizes)"
uid=$("$L" --info "$T/s" | sed -n 's/^series: //p')
"$L" --info --series "$uid" "$T/two" | grep -qx 'slices: 24'
ok $? "--series UID picks one"
err=$("$L" --info --series 1.2.3 "$T/two" 2>&1)
[ $? -eq 2 ] && grep -q -- '--series 1.2.3 is not here' <<<"$err"; ok $? "--series UID absent: refused by name"
"$L" --info "$T/two/B0003.dcm" | grep -qx 'slices: 10'; ok $? "one file given: its own series"

# a missing slice
cp -r "$T/s" "$T/miss"; rm "$T/miss/IM0011.dcm"
err=$("$L" --info "$T/miss" 2>&1)
[ $? -eq 1 ] && grep -q 'IM0012.dcm: 3 mm after slice 10 (IM0010.dcm) where the series steps 1.5 mm: 1 slice missing' <<<"$err"
ok $? "a missing slice: refused, naming the gap and the slices${err:+ ($err)}"
# a truncated slice
cp -r "$T/s" "$T/trunc"; truncate -s 2000 "$T/trunc/IM0005.dcm"
err=$("$L" --info "$T/trunc" 2>&1); rc=$?
[ $rc -eq 1 ] && grep -q 'IM0005.dcm: pixel data ends at byte [0-9]* but the file holds 2000 (truncated)' <<<"$err"
ok $? "a truncated slice: refused naming the file and the bytes"
cp -r "$T/rle" "$T/trle"; truncate -s 1500 "$T/trle/IM0009.dcm"
err=$("$L" --info "$T/trle" 2>&1)
[ $? -eq 1 ] && grep -q 'IM0009.dcm' <<<"$err"; ok $? "a truncated RLE slice: refused naming the file"
ph --out "$T/tilt/" --dicom-tilt 15
err=$("$L" --info "$T/tilt" 2>&1)
[ $? -eq 1 ] && grep -q 'gantry tilt or shear of 15 degrees' <<<"$err"; ok $? "a tilted series: refused naming the tilt${err:+ ($err)}"
# mixed sizes: slices of another size in the same series
uid=$("$L" --info "$T/s" | sed -n 's/^series: //p')
cp -r "$T/s" "$T/mixed"
"$P" --kind head --sizes 32x40x2 --type i16 --quiet --out "$T/mixed/" --dicom-prefix Z --dicom-series "$uid"
err=$("$L" --info "$T/mixed" 2>&1)
[ $? -eq 1 ] && grep -q 'Z0000.dcm: Columns x Rows 32x40, but IM0000.dcm of the same series has 48x40 (mixed sizes)' <<<"$err"
ok $? "mixed sizes: refused by name${err:+ ($err)}"
# rows and columns turned about the normal: the same voxels (an oblique
# in-plane orientation is no tilt); one such slice among axial ones: mixed
ph --out "$T/rot/" --dicom-rotate 30
same "$T/rot"; ok $? "rows/columns turned 30 degrees about the normal: same voxels"
cp -r "$T/s" "$T/mixo"; rm "$T/mixo/IM0004.dcm"
ph --out "$T/rot2/" --dicom-rotate 30 --dicom-series "$uid"
cp "$T/rot2/IM0004.dcm" "$T/mixo/"
err=$("$L" --info "$T/mixo" 2>&1)
[ $? -eq 1 ] && grep -q 'IM0004.dcm: ImageOrientationPatient .* differs from IM0000.dcm.s .* (mixed orientations)' <<<"$err"
ok $? "mixed orientations: refused by name${err:+ ($err)}"
# RGB
"$P" --kind head --sizes 16x16x4 --type u8 --quiet --out "$T/rgb/" --dicom-rgb
err=$("$L" --info "$T/rgb" 2>&1)
[ $? -eq 1 ] && grep -q 'IM0000.dcm: SamplesPerPixel 3, PhotometricInterpretation RGB unsupported' <<<"$err"
ok $? "RGB: refused by name${err:+ ($err)}"
# non-uniform spacing: a slice of another step in the same series
cp -r "$T/s" "$T/uneven"; rm "$T/uneven/IM0023.dcm"
"$P" --kind head --sizes 48x40x24 --type i16 --spacing 0.7,0.8,1.45 --quiet --out "$T/u2/" --dicom-series "$uid"
cp "$T/u2/IM0023.dcm" "$T/uneven/"
err=$("$L" --info "$T/uneven" 2>&1)
[ $? -eq 1 ] && grep -q 'IM0023.dcm: gap 0.35 mm after slice 22 (IM0022.dcm), the series steps 1.5 mm (tolerance 1%): non-uniform spacing' <<<"$err"
ok $? "non-uniform spacing: refused naming the gap and the slice${err:+ ($err)}"
err=$("$L" --info --format dicom "$T/s" 2>&1 >/dev/null); ok $? "--format dicom reads the folder"
err=$("$L" --info --format bogus "$T/s" 2>&1); [ $? -eq 2 ]; ok $? "--format bogus: exit 2"
err=$("$L" --info --series 'x y' "$T/s" 2>&1); [ $? -eq 2 ] && grep -q -- "--series 'x y'" <<<"$err"
ok $? "--series with a non-UID value: exit 2"
mkdir "$T/empty"; echo x >"$T/empty/a.txt"
err=$("$L" --info "$T/empty" 2>&1)
[ $? -eq 1 ] && grep -q 'no DICOM image among its 1 files' <<<"$err"; ok $? "a folder without DICOM: refused"
exit $((tap_failed > 0))
