/* loader/volume_dicom: DICOM series through GDCM, the only C++ of the loader,
 * behind the C reader interface of volume_int.h. Headers of every file are
 * scanned first (grouping, order, spacing, refusals), then each slice of
 * the chosen series is decoded into one buffer and rescaled. No exception
 * leaves this file: every error is a struct rtp_diag naming file and field. */
#define _Static_assert static_assert /* proto/shm.h's C11 spelling */

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <mutex>
#include <set>
#include <string>
#include <system_error>
#include <thread>
#include <vector>

#include <sys/stat.h>

#include <gdcmDirectory.h>
#include <gdcmImageReader.h>
#include <gdcmReader.h>
#include <gdcmScanner.h>
#include <gdcmTrace.h>
#include <gdcmUIDs.h>

extern "C" {
#include "loader/volume_int.h"
}

namespace
{

/* Slice positions along the normal may differ from the series' step by
 * this fraction of it (scanners write positions with 6 significant digits
 * or fewer; 1% is far below a missing slice, which doubles the gap). */
constexpr double GAP_TOL = 0.01;
/* Rows and columns of two slices are parallel within this (cosines). */
constexpr double IOP_TOL = 1e-4;

const gdcm::Tag T_SERIES(0x0020, 0x000e), T_DESC(0x0008, 0x103e), T_MODALITY(0x0008, 0x0060),
    T_ROWS(0x0028, 0x0010), T_COLS(0x0028, 0x0011), T_IPP(0x0020, 0x0032), T_IOP(0x0020, 0x0037),
    T_FRAMES(0x0028, 0x0008), T_SPP(0x0028, 0x0002), T_PHOTO(0x0028, 0x0004),
    T_BITS(0x0028, 0x0100), T_PIXREP(0x0028, 0x0103), T_PIXEL(0x7fe0, 0x0010);

struct slice {
    std::string file;
    double ipp[3];
    double pos; /* ipp along the normal */
};

struct series {
    std::string uid, desc, modality;
    unsigned rows = 0, cols = 0;
    std::vector<std::string> files;
};

const char *base(const std::string &f)
{
    size_t k = f.rfind('/');
    return f.c_str() + (k == std::string::npos ? 0 : k + 1);
}

/* Trailing spaces and NULs of a DICOM string. */
std::string trim(const char *s)
{
    std::string r = s ? s : "";
    while (!r.empty() && (r.back() == ' ' || r.back() == '\0'))
        r.pop_back();
    size_t k = 0;
    while (k < r.size() && r[k] == ' ')
        k++;
    return r.substr(k);
}

/* n backslash-separated numbers; false when fewer or not numbers. */
bool numbers(const char *s, double *v, int n)
{
    if (!s)
        return false;
    for (int i = 0; i < n; i++) {
        char *end;
        v[i] = strtod(s, &end);
        if (end == s || !std::isfinite(v[i]))
            return false;
        while (*end == ' ')
            end++;
        if (i < n - 1) {
            if (*end != '\\')
                return false;
            s = end + 1;
        }
    }
    return true;
}

unsigned uint_of(const char *s)
{
    return s ? (unsigned)strtoul(s, nullptr, 10) : 0;
}

std::string ts_name(const gdcm::TransferSyntax &ts)
{
    const char *uid = gdcm::TransferSyntax::GetTSString(ts);
    gdcm::UIDs u;
    std::string r = uid ? uid : "?";
    if (uid && u.SetFromUID(uid) && u.GetName())
        r += std::string(" (") + u.GetName() + ")";
    return r;
}

/* The transfer syntax a file's meta header names, with its name when GDCM
 * knows it; "?" when there is none. */
std::string meta_ts(const std::string &f)
{
    gdcm::Reader rd;
    rd.SetFileName(f.c_str());
    rd.ReadUpToTag(gdcm::Tag(0x0008, 0x0005)); /* fails past the meta header: fine */
    const gdcm::DataElement &de =
        rd.GetFile().GetHeader().GetDataElement(gdcm::Tag(0x0002, 0x0010));
    const gdcm::ByteValue *bv = de.GetByteValue();
    if (!bv || !bv->GetPointer())
        return "?";
    std::string uid = trim(std::string(bv->GetPointer(), bv->GetLength()).c_str());
    gdcm::UIDs u;
    if (u.SetFromUID(uid.c_str()) && u.GetName())
        return uid + " (" + u.GetName() + ")";
    return uid + " (unknown to this GDCM)";
}

/* The files to scan: those of the folder path, or of path's folder. */
int list_files(const std::string &path, bool is_dir, std::vector<std::string> &files,
               struct rtp_diag *diag)
{
    std::string dir = path;
    if (!is_dir) {
        size_t k = path.rfind('/');
        dir = k == std::string::npos ? "." : k == 0 ? "/" : path.substr(0, k);
    }
    gdcm::Directory d;
    d.Load(dir, false);
    for (const std::string &f : d.GetFilenames()) {
        struct stat st;
        /* regular files only: a FIFO would block the scanner */
        if (stat(f.c_str(), &st) == 0 && S_ISREG(st.st_mode))
            files.push_back(f);
    }
    std::sort(files.begin(), files.end());
    if (files.empty())
        return rtp_diag_set(diag, RTP_EFORMAT, "%s: no files in the folder", dir.c_str());
    return 0;
}

/* Stored value -> data value of one slice, with BitsStored and HighBit. */
struct pixfmt {
    unsigned bits, stored, high, pixrep;
};

/* The stored values of n voxels in place: shifted down by HighBit+1-
 * BitsStored, masked to BitsStored and sign-extended when signed; their
 * range into lo, hi. T is the allocated width (uint8_t, uint16_t). */
template <typename T> void unpack(T *v, size_t n, const pixfmt &pf, int32_t *lo, int32_t *hi)
{
    using S = std::make_signed_t<T>;
    int32_t mn = INT32_MAX, mx = INT32_MIN;
    if (pf.stored == pf.bits) {
        /* the usual case: nothing to mask; a loop the compiler vectorizes
         * (perf, 100 slices of 512^2: this file's loops were 38% of the
         * load with one general loop and a double rescale, 9% after) */
        if (pf.pixrep) {
            const S *sv = reinterpret_cast<const S *>(v);
            for (size_t i = 0; i < n; i++) {
                mn = sv[i] < mn ? sv[i] : mn;
                mx = sv[i] > mx ? sv[i] : mx;
            }
        } else {
            for (size_t i = 0; i < n; i++) {
                mn = v[i] < mn ? v[i] : mn;
                mx = v[i] > mx ? v[i] : mx;
            }
        }
    } else {
        unsigned shift = pf.high + 1 - pf.stored;
        uint32_t mask = (1u << pf.stored) - 1u;
        uint32_t sign = pf.pixrep ? 1u << (pf.stored - 1) : 0;
        for (size_t i = 0; i < n; i++) {
            uint32_t u = ((uint32_t)v[i] >> shift) & mask;
            int32_t x = (int32_t)(u ^ sign) - (int32_t)sign; /* sign-extends */
            mn = x < mn ? x : mn;
            mx = x > mx ? x : mx;
            v[i] = (T)x;
        }
    }
    *lo = mn;
    *hi = mx;
}

/* dst[i] = slope * src[i] + inter over n voxels, in integers (the caller
 * checked that the results fit D). */
template <typename S, typename D>
void rescale_int(const S *src, size_t n, int32_t slope, int32_t inter, D *dst)
{
    for (size_t i = 0; i < n; i++)
        dst[i] = (D)((int32_t)src[i] * slope + inter);
}

template <typename S>
void rescale_f32(const S *src, size_t n, double slope, double inter, float *dst)
{
    for (size_t i = 0; i < n; i++)
        dst[i] = (float)(slope * src[i] + inter);
}

template <typename S>
void rescale_to(const S *src, size_t n, double slope, double inter, enum rtp_voxel t, void *dst)
{
    if (t == RTP_VOXEL_I16)
        rescale_int(src, n, (int32_t)slope, (int32_t)inter, static_cast<int16_t *>(dst));
    else if (t == RTP_VOXEL_U16)
        rescale_int(src, n, (int32_t)slope, (int32_t)inter, static_cast<uint16_t *>(dst));
    else
        rescale_f32(src, n, slope, inter, static_cast<float *>(dst));
}

bool integral(double v)
{
    return v == std::floor(v) && std::fabs(v) < 1e9;
}

struct reader {
    const char *path = nullptr;
    const rtp_volume_read_opts *o = nullptr;
    rtp_volume *out = nullptr;
    rtp_diag *diag = nullptr;
    gdcm::Scanner sc;
    std::vector<std::string> files;
    std::map<std::string, series> by_uid;
    const series *ser = nullptr;
    std::vector<slice> slices; /* sorted along the normal */
    bool multiframe = false;
    unsigned nz = 0;
    double spacing[3] = {1, 1, 1};
    std::string ts;
};

const char *get(const reader &r, const std::string &f, const gdcm::Tag &t)
{
    return r.sc.GetValue(f.c_str(), t);
}

/* Scans every file's header and groups the DICOM images by series; notes
 * the files that are not DICOM images. */
int scan(reader &r, bool is_dir)
{
    for (const gdcm::Tag &t : {T_SERIES, T_DESC, T_MODALITY, T_ROWS, T_COLS, T_IPP, T_IOP, T_FRAMES,
                               T_SPP, T_PHOTO, T_BITS, T_PIXREP})
        r.sc.AddTag(t);
    if (!is_dir) {
        /* a multi-frame file is the whole volume: its folder is not read */
        r.files.assign(1, r.path);
        if (r.sc.Scan(r.files) && r.sc.IsKey(r.path) && uint_of(get(r, r.path, T_FRAMES)) > 1 &&
            get(r, r.path, T_SERIES)) {
            series &s = r.by_uid[trim(get(r, r.path, T_SERIES))];
            s.uid = trim(get(r, r.path, T_SERIES));
            s.desc = trim(get(r, r.path, T_DESC));
            s.modality = trim(get(r, r.path, T_MODALITY));
            s.rows = uint_of(get(r, r.path, T_ROWS));
            s.cols = uint_of(get(r, r.path, T_COLS));
            s.files = r.files;
            return 0;
        }
        r.files.clear();
    }
    int rc = list_files(r.path, is_dir, r.files, r.diag);
    if (rc)
        return rc;
    /* the scanner reads each header up to the last tag asked, never the
     * pixel data */
    if (!r.sc.Scan(r.files))
        return rtp_diag_set(r.diag, RTP_EIO, "%s: GDCM cannot scan the folder", r.path);
    unsigned ignored = 0, broken = 0;
    std::string first_ignored, first_broken, broken_ts;
    for (const std::string &f : r.files) {
        if (!r.sc.IsKey(f.c_str()) && rtp_volume_is_dicom(f.c_str())) {
            /* DICM at byte 128 but GDCM cannot parse it: an unknown
             * transfer syntax, most often; the file meta header says */
            if (!broken++) {
                first_broken = f;
                broken_ts = meta_ts(f);
            }
            continue;
        }
        if (!r.sc.IsKey(f.c_str()) || !get(r, f, T_SERIES) || !get(r, f, T_ROWS)) {
            if (!ignored++)
                first_ignored = f;
            continue;
        }
        series &s = r.by_uid[trim(get(r, f, T_SERIES))];
        if (s.files.empty()) {
            s.uid = trim(get(r, f, T_SERIES));
            s.desc = trim(get(r, f, T_DESC));
            s.modality = trim(get(r, f, T_MODALITY));
            s.rows = uint_of(get(r, f, T_ROWS));
            s.cols = uint_of(get(r, f, T_COLS));
        }
        s.files.push_back(f);
    }
    if (ignored)
        fprintf(stderr, "rtp-loader: note: %s: ignored %u file%s that %s no DICOM image (%s%s)\n",
                r.path, ignored, ignored == 1 ? "" : "s", ignored == 1 ? "is" : "are",
                base(first_ignored), ignored > 1 ? ", ..." : "");
    if (broken && r.by_uid.empty())
        return rtp_diag_set(
            r.diag, RTP_EUNSUP, "%s: GDCM cannot parse this DICOM file (transfer syntax %s)%s",
            first_broken.c_str(), broken_ts.c_str(), broken > 1 ? "; nor the others" : "");
    if (broken)
        fprintf(stderr,
                "rtp-loader: note: %s: ignored %u DICOM file%s GDCM cannot parse (%s: transfer "
                "syntax %s)\n",
                r.path, broken, broken == 1 ? "" : "s", base(first_broken), broken_ts.c_str());
    if (r.by_uid.empty())
        return rtp_diag_set(r.diag, RTP_EFORMAT,
                            "%s: no DICOM image among its %zu files (no SeriesInstanceUID with "
                            "Rows)",
                            r.path, r.files.size());
    return 0;
}

/* Picks the series: --series, the one of the file given, or the only one. */
int pick(reader &r, bool is_dir)
{
    std::string want;
    if (r.o->series)
        want = r.o->series;
    else if (!is_dir) {
        /* the folder's listing names it DIR/NAME ("./NAME" for "NAME") */
        std::string key = r.path;
        for (const std::string &f : r.files)
            if (strcmp(base(f), base(key)) == 0)
                key = f;
        const char *u = r.sc.IsKey(key.c_str()) ? get(r, key, T_SERIES) : nullptr;
        if (!u)
            return rtp_diag_set(r.diag, RTP_EFORMAT, "%s: not a DICOM image (no SeriesInstanceUID)",
                                r.path);
        want = trim(u);
    }
    if (want.empty() && r.by_uid.size() == 1) {
        r.ser = &r.by_uid.begin()->second;
        return 0;
    }
    auto it = want.empty() ? r.by_uid.end() : r.by_uid.find(want);
    if (it != r.by_uid.end()) {
        r.ser = &it->second;
        return 0;
    }
    /* the whole list on stderr; the message holds what fits */
    std::string list;
    for (const auto &kv : r.by_uid) {
        const series &s = kv.second;
        fprintf(stderr, "rtp-loader: %s: series %s '%s' %s, %zu files, %ux%u\n", r.path,
                s.uid.c_str(), s.desc.c_str(), s.modality.c_str(), s.files.size(), s.cols, s.rows);
        list += (list.empty() ? "" : ", ") + s.uid + " (" + std::to_string(s.files.size()) + ")";
    }
    if (!want.empty())
        return rtp_diag_set(r.diag, RTP_EINVAL, "%s: --series %s is not here; it holds %s", r.path,
                            want.c_str(), list.c_str());
    return rtp_diag_set(r.diag, RTP_EINVAL, "%s holds %zu series: pick one with --series UID: %s",
                        r.path, r.by_uid.size(), list.c_str());
}

/* Checks what every slice of the series must share, then sorts them by
 * ImagePositionPatient along the normal of ImageOrientationPatient and
 * derives the slice step from the positions. */
int order(reader &r)
{
    const series &s = *r.ser;
    const std::string &f0 = s.files[0];
    for (const std::string &f : s.files) {
        unsigned spp = uint_of(get(r, f, T_SPP));
        std::string photo = trim(get(r, f, T_PHOTO));
        if (spp > 1 || photo.rfind("RGB", 0) == 0 || photo.rfind("YBR", 0) == 0 ||
            photo == "PALETTE COLOR")
            return rtp_diag_set(r.diag, RTP_EUNSUP,
                                "%s: SamplesPerPixel %u, PhotometricInterpretation %s "
                                "unsupported: want one grayscale sample (MONOCHROME1/2)",
                                f.c_str(), spp ? spp : 1, photo.c_str());
        unsigned rows = uint_of(get(r, f, T_ROWS)), cols = uint_of(get(r, f, T_COLS));
        if (rows != s.rows || cols != s.cols)
            return rtp_diag_set(r.diag, RTP_EUNSUP,
                                "%s: Columns x Rows %ux%u, but %s of the same series has %ux%u "
                                "(mixed sizes)",
                                f.c_str(), cols, rows, base(f0), s.cols, s.rows);
        unsigned bits = uint_of(get(r, f, T_BITS));
        if (bits != 8 && bits != 16)
            return rtp_diag_set(r.diag, RTP_EUNSUP,
                                "%s: BitsAllocated %u unsupported: want 8 or 16", f.c_str(), bits);
        if (bits != uint_of(get(r, f0, T_BITS)) ||
            uint_of(get(r, f, T_PIXREP)) != uint_of(get(r, f0, T_PIXREP)))
            return rtp_diag_set(r.diag, RTP_EUNSUP,
                                "%s: BitsAllocated/PixelRepresentation %u/%u differ from %s's",
                                f.c_str(), bits, uint_of(get(r, f, T_PIXREP)), base(f0));
    }
    if (s.rows < 1 || s.cols < 1 || s.rows > RTP_VOLUME_DIM_MAX || s.cols > RTP_VOLUME_DIM_MAX)
        return rtp_diag_set(r.diag, RTP_ERANGE, "%s: Columns x Rows %ux%u: outside 1..%d",
                            f0.c_str(), s.cols, s.rows, RTP_VOLUME_DIM_MAX);
    unsigned frames = uint_of(get(r, f0, T_FRAMES));
    if (s.files.size() == 1) {
        /* one file: a single slice, or multi-frame (GDCM reads its
         * spacing from the functional groups or SpacingBetweenSlices) */
        r.multiframe = frames > 1;
        r.nz = frames > 1 ? frames : 1;
        r.slices.push_back({f0, {0, 0, 0}, 0});
        return 0;
    }
    for (const std::string &f : s.files)
        if (uint_of(get(r, f, T_FRAMES)) > 1)
            return rtp_diag_set(r.diag, RTP_EUNSUP,
                                "%s: NumberOfFrames %u in a series of %zu files: want one "
                                "multi-frame file or single-frame slices",
                                f.c_str(), uint_of(get(r, f, T_FRAMES)), s.files.size());
    double iop0[6];
    if (!numbers(get(r, f0, T_IOP), iop0, 6))
        return rtp_diag_set(r.diag, RTP_EFORMAT,
                            "%s: ImageOrientationPatient '%s' missing or not 6 numbers: cannot "
                            "order the slices",
                            f0.c_str(), trim(get(r, f0, T_IOP)).c_str());
    double n[3] = {iop0[1] * iop0[5] - iop0[2] * iop0[4], iop0[2] * iop0[3] - iop0[0] * iop0[5],
                   iop0[0] * iop0[4] - iop0[1] * iop0[3]};
    double nl = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    if (!(nl > 0.5))
        return rtp_diag_set(r.diag, RTP_EFORMAT,
                            "%s: ImageOrientationPatient '%s': rows and columns are not "
                            "orthogonal unit vectors",
                            f0.c_str(), trim(get(r, f0, T_IOP)).c_str());
    for (double &c : n)
        c /= nl;
    for (const std::string &f : s.files) {
        double iop[6];
        if (!numbers(get(r, f, T_IOP), iop, 6))
            return rtp_diag_set(r.diag, RTP_EFORMAT,
                                "%s: ImageOrientationPatient '%s' missing or not 6 numbers",
                                f.c_str(), trim(get(r, f, T_IOP)).c_str());
        for (int k = 0; k < 6; k++)
            if (std::fabs(iop[k] - iop0[k]) > IOP_TOL)
                return rtp_diag_set(r.diag, RTP_EUNSUP,
                                    "%s: ImageOrientationPatient %s differs from %s's %s (mixed "
                                    "orientations)",
                                    f.c_str(), trim(get(r, f, T_IOP)).c_str(), base(f0),
                                    trim(get(r, f0, T_IOP)).c_str());
        slice sl{f, {0, 0, 0}, 0};
        if (!numbers(get(r, f, T_IPP), sl.ipp, 3))
            return rtp_diag_set(r.diag, RTP_EFORMAT,
                                "%s: ImagePositionPatient '%s' missing or not 3 numbers: cannot "
                                "order the slices",
                                f.c_str(), trim(get(r, f, T_IPP)).c_str());
        sl.pos = sl.ipp[0] * n[0] + sl.ipp[1] * n[1] + sl.ipp[2] * n[2];
        r.slices.push_back(sl);
    }
    std::stable_sort(r.slices.begin(), r.slices.end(),
                     [](const slice &a, const slice &b) { return a.pos < b.pos; });
    size_t ns = r.slices.size();
    std::vector<double> gaps;
    for (size_t i = 0; i + 1 < ns; i++)
        gaps.push_back(r.slices[i + 1].pos - r.slices[i].pos);
    std::vector<double> sorted = gaps;
    std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
    double step = sorted[sorted.size() / 2];
    for (size_t i = 0; i + 1 < ns; i++) {
        const slice &a = r.slices[i], &b = r.slices[i + 1];
        double g = gaps[i];
        if (g <= 1e-6 * (std::fabs(step) + 1))
            return rtp_diag_set(r.diag, RTP_EFORMAT,
                                "%s and %s: the same ImagePositionPatient along the normal "
                                "(%.6g mm): duplicate slices",
                                a.file.c_str(), base(b.file), a.pos);
        double k = std::round(g / step);
        if (k >= 2 && std::fabs(g - k * step) <= GAP_TOL * step)
            return rtp_diag_set(r.diag, RTP_EFORMAT,
                                "%s: %.6g mm after slice %zu (%s) where the series steps %.6g "
                                "mm: %.0f slice%s missing",
                                b.file.c_str(), g, i, base(a.file), step, k - 1,
                                k - 1 > 1 ? "s" : "");
        if (std::fabs(g - step) > GAP_TOL * step)
            return rtp_diag_set(r.diag, RTP_EFORMAT,
                                "%s: gap %.6g mm after slice %zu (%s), the series steps %.6g mm "
                                "(tolerance %g%%): non-uniform spacing",
                                b.file.c_str(), g, i, base(a.file), step, 100 * GAP_TOL);
        double d[3], perp = 0;
        for (int c = 0; c < 3; c++) {
            d[c] = b.ipp[c] - a.ipp[c] - g * n[c];
            perp += d[c] * d[c];
        }
        perp = std::sqrt(perp);
        if (perp > GAP_TOL * step)
            return rtp_diag_set(r.diag, RTP_EUNSUP,
                                "%s: moves %.3g mm across the slice plane per %.6g mm step (a "
                                "gantry tilt or shear of %.2g degrees): resample it first",
                                b.file.c_str(), perp, g, std::atan2(perp, g) * 180 / M_PI);
    }
    r.spacing[2] = step;
    r.nz = (unsigned)ns;
    if (r.nz > RTP_VOLUME_DIM_MAX)
        return rtp_diag_set(r.diag, RTP_ERANGE, "%s: %u slices: more than %d", r.path, r.nz,
                            RTP_VOLUME_DIM_MAX);
    return 0;
}

struct rescale {
    double slope, inter;
    int32_t lo, hi; /* stored range of the slice */
};

/* Decodes every slice into one buffer of stored values (bits 8 or 16),
 * then rescales in place or into a wider buffer. */
/* What decoding shares across slices (and threads: each slice writes only
 * its own part of buf, rs and early). */
struct decoding {
    size_t per = 0, bpv = 0;
    unsigned bits = 0;
    uint8_t *buf = nullptr;
    std::vector<rescale> rs;
    /* 16-bit slices whose integer rescale fits 16 bits whatever they hold
     * (BitsStored bounds them) are rescaled in place while in cache: a
     * second pass over 200 MiB cost ~40 ms of a 512x512x400 load */
    std::vector<char> early;
    enum rtp_voxel early_t = RTP_VOXEL_UNKNOWN; /* set by slice 0, read by the others */
    pixfmt pf0{};
};

/* Reads, checks, decodes and unpacks slice z (all frames of a multi-frame
 * file) into its place; slice 0 first and alone: it sets pf0, the transfer
 * syntax, the in-plane spacing and early_t. */
int decode_slice(reader &r, decoding &dc, size_t z, struct rtp_diag *diag)
{
    size_t per = dc.per, bpv = dc.bpv, nx = r.ser->cols, ny = r.ser->rows;
    unsigned bits = dc.bits;
    uint8_t *buf = dc.buf;
    pixfmt &pf0 = dc.pf0;
    const std::string &f = r.slices[z].file;
    gdcm::ImageReader ir;
    ir.SetFileName(f.c_str());
    if (!ir.Read())
        return rtp_diag_set(diag, RTP_EFORMAT,
                            "%s: GDCM cannot read the image (truncated or corrupt)", f.c_str());
    const gdcm::Image &im = ir.GetImage();
    const gdcm::PixelFormat &px = im.GetPixelFormat();
    pixfmt pf{px.GetBitsAllocated(), px.GetBitsStored(), px.GetHighBit(),
              px.GetPixelRepresentation()};
    if (z == 0) {
        pf0 = pf;
        r.ts = ts_name(im.GetTransferSyntax());
        const double *sp = im.GetSpacing();
        r.spacing[0] = sp[0];
        r.spacing[1] = sp[1];
        if (r.multiframe)
            r.spacing[2] = sp[2];
    }
    unsigned frames = r.multiframe ? r.nz : 1;
    if (pf.bits != bits || pf.stored < 1 || pf.stored > pf.bits || pf.high >= pf.bits ||
        pf.high + 1 < pf.stored || px.GetSamplesPerPixel() != 1)
        return rtp_diag_set(diag, RTP_EUNSUP,
                            "%s: BitsAllocated %u BitsStored %u HighBit %u SamplesPerPixel "
                            "%u unsupported",
                            f.c_str(), pf.bits, pf.stored, pf.high, px.GetSamplesPerPixel());
    if (pf.stored != pf0.stored || pf.high != pf0.high)
        return rtp_diag_set(diag, RTP_EUNSUP, "%s: BitsStored/HighBit %u/%u differ from %s's",
                            f.c_str(), pf.stored, pf.high, base(r.slices[0].file));
    uint64_t want = (uint64_t)per * frames * bpv;
    if (im.GetBufferLength() != want)
        return rtp_diag_set(diag, RTP_EFORMAT,
                            "%s: pixel data of %lu bytes where %zux%zux%u of %u bits need "
                            "%llu",
                            f.c_str(), im.GetBufferLength(), nx, ny, frames, bits,
                            (unsigned long long)want);
    const gdcm::ByteValue *bv = im.GetDataElement().GetByteValue();
    if (bv) {
        /* GDCM pads a truncated native pixel data element with zeros:
         * its values must end inside the file */
        gdcm::Reader hr;
        hr.SetFileName(f.c_str());
        std::set<gdcm::Tag> skip{T_PIXEL};
        struct stat st;
        uint64_t end = 0;
        if (hr.ReadUpToTag(T_PIXEL, skip))
            end = (uint64_t)hr.GetStreamCurrentPosition() + bv->GetLength();
        if (stat(f.c_str(), &st) != 0 || end == 0 || (uint64_t)st.st_size < end)
            return rtp_diag_set(diag, RTP_EFORMAT,
                                "%s: pixel data ends at byte %llu but the file holds %llu "
                                "(truncated)",
                                f.c_str(), (unsigned long long)end, (unsigned long long)st.st_size);
    }
    /* straight into the volume: one copy fewer than through a buffer */
    if (!im.GetBuffer(reinterpret_cast<char *>(buf) + z * per * bpv))
        return rtp_diag_set(diag, RTP_EUNSUP,
                            "%s: GDCM cannot decode its pixel data (transfer syntax %s; "
                            "truncated, or a codec this GDCM lacks)",
                            f.c_str(), ts_name(im.GetTransferSyntax()).c_str());
    for (unsigned k = 0; k < frames; k++) {
        size_t zz = z + k;
        rescale &q = dc.rs[zz];
        q.slope = im.GetSlope();
        q.inter = im.GetIntercept();
        if (!std::isfinite(q.slope) || q.slope == 0 || !std::isfinite(q.inter))
            return rtp_diag_set(diag, RTP_ERANGE,
                                "%s: RescaleSlope %g RescaleIntercept %g unusable", f.c_str(),
                                q.slope, q.inter);
        uint8_t *dst = buf + zz * per * bpv;
        if (bits == 8) {
            unpack(dst, per, pf, &q.lo, &q.hi);
            continue;
        }
        unpack(reinterpret_cast<uint16_t *>(dst), per, pf, &q.lo, &q.hi);
        if (q.slope == 1 && q.inter == 0)
            continue;
        double smin = pf.pixrep ? -std::ldexp(1.0, (int)pf.stored - 1) : 0;
        double smax = pf.pixrep ? std::ldexp(1.0, (int)pf.stored - 1) - 1
                                : std::ldexp(1.0, (int)pf.stored) - 1;
        double a = q.slope * smin + q.inter, b = q.slope * smax + q.inter;
        double wlo = std::min(a, b), whi = std::max(a, b);
        enum rtp_voxel fit = !integral(q.slope) || !integral(q.inter) ? RTP_VOXEL_UNKNOWN
                             : wlo >= INT16_MIN && whi <= INT16_MAX   ? RTP_VOXEL_I16
                             : wlo >= 0 && whi <= UINT16_MAX          ? RTP_VOXEL_U16
                                                                      : RTP_VOXEL_UNKNOWN;
        if (zz == 0)
            dc.early_t = fit;
        if (fit == RTP_VOXEL_UNKNOWN || fit != dc.early_t)
            continue;
        if (pf.pixrep)
            rescale_to(reinterpret_cast<const int16_t *>(dst), per, q.slope, q.inter, fit, dst);
        else
            rescale_to(reinterpret_cast<const uint16_t *>(dst), per, q.slope, q.inter, fit, dst);
        dc.early[zz] = 1;
    }
    return 0;
}

/* Decodes slices 1.. on up to 8 threads (JPEG and the like are CPU-bound
 * per slice: 512x512x400 JPEG lossless took 1375 ms on one thread, 850 ms
 * on 2 cores); the first failure by slice order is the one reported. */
int decode_rest(reader &r, decoding &dc)
{
    size_t n = r.slices.size();
    std::atomic<size_t> next{1}, done{1};
    std::atomic<bool> failed{false};
    std::mutex mu;
    size_t bad_z = SIZE_MAX;
    int bad_rc = 0;
    struct rtp_diag bad_diag = {{0}};
    auto work = [&](bool main_thread) {
        struct rtp_diag d = {{0}};
        for (size_t z; !failed && (z = next++) < n;) {
            int rc = 0;
            try {
                rc = r.o->stop && *r.o->stop ? RTP_EINTR : decode_slice(r, dc, z, &d);
            } catch (const std::exception &e) {
                rc = rtp_diag_set(&d, RTP_ENOMEM, "%s: %s", r.slices[z].file.c_str(), e.what());
            }
            if (rc) {
                std::lock_guard<std::mutex> g(mu);
                if (z < bad_z) {
                    bad_z = z;
                    bad_rc = rc;
                    bad_diag = d;
                }
                failed = true;
                break;
            }
            size_t k = ++done;
            if (main_thread && r.o->progress)
                r.o->progress(r.o->progress_user, (double)k / (double)n);
        }
    };
    unsigned nt = std::min(8u, std::max(1u, std::thread::hardware_concurrency()));
    std::vector<std::thread> th;
    for (unsigned i = 1; i < nt && i < n; i++) {
        try {
            th.emplace_back(work, false);
        } catch (const std::system_error &) {
            break; /* fewer threads: the others take the slices */
        }
    }
    work(true);
    for (std::thread &t : th)
        t.join();
    if (bad_rc && bad_rc != RTP_EINTR)
        *r.diag = bad_diag;
    return bad_rc;
}

int decode(reader &r)
{
    const series &s = *r.ser;
    size_t nx = s.cols, ny = s.rows, per = nx * ny;
    unsigned bits = uint_of(get(r, s.files[0], T_BITS));
    size_t bpv = bits / 8;
    uint64_t total = (uint64_t)per * r.nz * bpv;
    uint8_t *buf = static_cast<uint8_t *>(malloc(total ? total : 1));
    if (!buf) {
        char b1[32];
        return rtp_diag_set(r.diag, RTP_ENOMEM, "%s: %ux%ux%u slices need %s", r.path, s.cols,
                            s.rows, r.nz, rtp_volume_bytes_str(total, b1));
    }
    r.out->heap_ = buf;
    decoding dc;
    dc.per = per;
    dc.bpv = bpv;
    dc.bits = bits;
    dc.buf = buf;
    dc.rs.resize(r.nz);
    dc.early.assign(r.nz, 0);
    if (r.o->stop && *r.o->stop)
        return RTP_EINTR;
    int rc = decode_slice(r, dc, 0, r.diag);
    if (!rc)
        rc = decode_rest(r, dc);
    if (rc)
        return rc;
    if (r.o->progress)
        r.o->progress(r.o->progress_user, 1.0);
    const std::vector<rescale> &rs = dc.rs;
    const std::vector<char> &early = dc.early;
    enum rtp_voxel early_t = dc.early_t;
    const pixfmt &pf0 = dc.pf0;
    /* the output type: the stored one when no slice rescales; i16 (or u16)
     * when slopes and intercepts are integers and the values fit; f32 else */
    bool identity = true, ints = true;
    double lo = INFINITY, hi = -INFINITY;
    for (const rescale &q : rs) {
        identity = identity && q.slope == 1 && q.inter == 0;
        ints = ints && integral(q.slope) && integral(q.inter);
        double a = q.slope * q.lo + q.inter, b = q.slope * q.hi + q.inter;
        lo = std::min(lo, std::min(a, b));
        hi = std::max(hi, std::max(a, b));
    }
    bool sgn = pf0.pixrep != 0;
    enum rtp_voxel stored =
        bits == 8 ? (sgn ? RTP_VOXEL_I8 : RTP_VOXEL_U8) : (sgn ? RTP_VOXEL_I16 : RTP_VOXEL_U16);
    enum rtp_voxel t = stored;
    if (!identity)
        t = !ints                                ? RTP_VOXEL_F32
            : lo >= INT16_MIN && hi <= INT16_MAX ? RTP_VOXEL_I16
            : lo >= 0 && hi <= UINT16_MAX        ? RTP_VOXEL_U16
                                                 : RTP_VOXEL_F32;
    r.out->type = t;
    r.out->nbytes = (uint64_t)per * r.nz * rtp_voxel_size(t);
    if (identity) {
        r.out->data = buf;
        return 0;
    }
    uint8_t *dst = buf;
    if (rtp_voxel_size(t) != bpv) {
        dst = static_cast<uint8_t *>(malloc(r.out->nbytes));
        if (!dst) {
            char b1[32];
            return rtp_diag_set(r.diag, RTP_ENOMEM, "%s: rescaled voxels need %s", r.path,
                                rtp_volume_bytes_str(r.out->nbytes, b1));
        }
    }
    for (size_t z = 0; z < r.nz; z++) {
        /* a slice rescaled early holds early_t data values */
        double slope = early[z] ? 1 : rs[z].slope, inter = early[z] ? 0 : rs[z].inter;
        enum rtp_voxel from = early[z] ? early_t : stored;
        if (from == t && slope == 1 && inter == 0 && dst == buf)
            continue;
        void *d = dst + z * per * rtp_voxel_size(t);
        const uint8_t *b = buf + z * per * bpv;
        if (from == RTP_VOXEL_U8)
            rescale_to(b, per, slope, inter, t, d);
        else if (from == RTP_VOXEL_I8)
            rescale_to(reinterpret_cast<const int8_t *>(b), per, slope, inter, t, d);
        else if (from == RTP_VOXEL_U16)
            rescale_to(reinterpret_cast<const uint16_t *>(b), per, slope, inter, t, d);
        else
            rescale_to(reinterpret_cast<const int16_t *>(b), per, slope, inter, t, d);
    }
    if (dst != buf) {
        free(buf);
        r.out->heap_ = dst;
    }
    r.out->data = dst;
    return 0;
}

int read_series(reader &r)
{
    struct stat st;
    bool is_dir = stat(r.path, &st) == 0 && S_ISDIR(st.st_mode);
    int rc = scan(r, is_dir);
    if (!rc)
        rc = pick(r, is_dir);
    if (!rc)
        rc = order(r);
    if (!rc)
        rc = decode(r);
    if (rc)
        return rc;
    const series &s = *r.ser;
    rtp_volume *out = r.out;
    out->sizes[0] = s.cols;
    out->sizes[1] = s.rows;
    out->sizes[2] = r.nz;
    for (int i = 0; i < 3; i++) {
        if (!(r.spacing[i] > 0) || !std::isfinite(r.spacing[i]))
            return rtp_diag_set(r.diag, RTP_ERANGE, "%s: %s %g is not a positive number", r.path,
                                i < 2 ? "PixelSpacing" : "slice spacing", r.spacing[i]);
        out->spacing[i] = (float)r.spacing[i];
    }
    out->big_endian = false;
    snprintf(out->format, sizeof out->format, "dicom");
    /* never a patient field: only what identifies the series technically */
    snprintf(out->info_extra, sizeof out->info_extra,
             "series: %s\nseries_description: %s\nmodality: %s\ntransfer_syntax: %s\nslices: %u\n",
             s.uid.c_str(), s.desc.c_str(), s.modality.c_str(), r.ts.c_str(), r.nz);
    return 0;
}

} // namespace

extern "C" int rtp_volume_read_dicom(const char *path, const struct rtp_volume_read_opts *o,
                                     struct rtp_volume *out, struct rtp_diag *diag)
{
    /* GDCM reports on std::cerr itself; our messages say what matters */
    gdcm::Trace::SetWarning(false);
    gdcm::Trace::SetDebug(false);
    gdcm::Trace::SetError(false);
    try {
        reader r;
        r.path = path;
        r.o = o;
        r.out = out;
        r.diag = diag;
        return read_series(r);
    } catch (const std::bad_alloc &) {
        return rtp_diag_set(diag, RTP_ENOMEM, "%s: out of memory reading DICOM", path);
    } catch (const std::exception &e) {
        return rtp_diag_set(diag, RTP_EFORMAT, "%s: DICOM: %s", path, e.what());
    } catch (...) {
        return rtp_diag_set(diag, RTP_EFORMAT, "%s: DICOM: GDCM failed", path);
    }
}
