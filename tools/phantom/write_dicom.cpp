/* rtp-phantom's DICOM writer through GDCM (the only C++ of the tools): CT
 * slices, one file each or one multi-frame file, so the loader's DICOM
 * tests and bench have volumes whose truth is the NRRD of the same phantom. */
#define _Static_assert static_assert /* proto/shm.h's C11 spelling */

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <new>
#include <string>
#include <vector>

#include <sys/stat.h>
#include <unistd.h>

#include <gdcmImageChangeTransferSyntax.h>
#include <gdcmImageWriter.h>
#include <gdcmTrace.h>
#include <gdcmUIDGenerator.h>

extern "C" {
#include "tools/phantom/dicom_writer.h"
}

struct rtp_dicom_writer {
    rtp_dicom_write_desc d;
    std::string out, prefix, description;
    std::string study_uid, series_uid, frame_uid;
    std::vector<uint8_t> frames; /* multi-frame: every slice, stored form */
    std::vector<uint8_t> slice;  /* one slice, stored form */
};

enum rtp_dicom_syntax rtp_dicom_syntax_parse(const char *s)
{
    static const char *names[RTP_DICOM_SYNTAX_COUNT] = {"",       "raw", "rle", "jpeg-lossless",
                                                        "jpegls", "j2k"};
    for (int i = 1; s && i < RTP_DICOM_SYNTAX_COUNT; i++)
        if (strcmp(s, names[i]) == 0)
            return (enum rtp_dicom_syntax)i;
    return RTP_DICOM_SYNTAX_COUNT;
}

static gdcm::TransferSyntax::TSType ts_of(enum rtp_dicom_syntax s)
{
    switch (s) {
    case RTP_DICOM_SYNTAX_RLE:
        return gdcm::TransferSyntax::RLELossless;
    case RTP_DICOM_SYNTAX_JPEG:
        return gdcm::TransferSyntax::JPEGLosslessProcess14_1;
    case RTP_DICOM_SYNTAX_JPEGLS:
        return gdcm::TransferSyntax::JPEGLSLossless;
    case RTP_DICOM_SYNTAX_J2K:
        return gdcm::TransferSyntax::JPEG2000Lossless;
    default:
        return gdcm::TransferSyntax::ExplicitVRLittleEndian;
    }
}

/* Bytes of one stored voxel. */
static size_t stored_size(const rtp_dicom_write_desc &d)
{
    return (d.type == RTP_VOXEL_U8 ? 1 : 2) * (d.rgb ? 3 : 1);
}

/* i16 goes out as u16 + 32768 with RescaleIntercept -32768, as CT often
 * stores unsigned values and a negative intercept: the loader's rescale and
 * PixelRepresentation paths get exercised by every i16 test. */
static void to_stored(const rtp_dicom_writer *w, const void *voxels, uint8_t *dst)
{
    size_t n = (size_t)w->d.sizes[0] * w->d.sizes[1];
    if (w->d.type == RTP_VOXEL_I16 && w->d.slope != 0) {
        const int16_t *s = static_cast<const int16_t *>(voxels);
        int16_t *o = reinterpret_cast<int16_t *>(dst);
        for (size_t i = 0; i < n; i++) {
            double v = std::round((s[i] - w->d.inter) / w->d.slope);
            o[i] = (int16_t)(v < INT16_MIN ? INT16_MIN : v > INT16_MAX ? INT16_MAX : v);
            if (w->d.bits_stored == 12) /* junk above BitsStored: readers must mask it */
                o[i] = (int16_t)(uint16_t)(((uint16_t)o[i] & 0x0fffu) | 0xa000u);
        }
    } else if (w->d.type == RTP_VOXEL_I16) {
        const int16_t *s = static_cast<const int16_t *>(voxels);
        uint16_t *o = reinterpret_cast<uint16_t *>(dst);
        for (size_t i = 0; i < n; i++)
            o[i] = (uint16_t)(s[i] + 32768);
    } else if (w->d.rgb) {
        const uint8_t *s = static_cast<const uint8_t *>(voxels);
        for (size_t i = 0; i < n; i++)
            dst[3 * i] = dst[3 * i + 1] = dst[3 * i + 2] = s[i];
    } else {
        memcpy(dst, voxels, n * stored_size(w->d));
    }
}

/* A string attribute, padded to even length as the standard wants. */
static void put(gdcm::DataSet &ds, uint16_t g, uint16_t e, gdcm::VR vr, const char *v)
{
    std::string s(v);
    if (s.size() % 2)
        s += vr == gdcm::VR::UI ? '\0' : ' ';
    gdcm::DataElement de(gdcm::Tag(g, e));
    de.SetVR(vr);
    de.SetByteValue(s.data(), (uint32_t)s.size());
    ds.Replace(de);
}

/* Writes one file of nframes frames starting at slice z (frames: the
 * stored voxels). */
static int write_file(rtp_dicom_writer *w, const std::string &name, uint32_t z, uint32_t nframes,
                      const uint8_t *frames, struct rtp_diag *diag)
{
    const rtp_dicom_write_desc &d = w->d;
    const double pi = 3.14159265358979323846;
    double shift = tan(d.tilt_deg * pi / 180.0) * d.spacing[2];
    gdcm::ImageWriter wr;
    gdcm::Image &im = wr.GetImage();
    im.SetNumberOfDimensions(nframes > 1 ? 3 : 2);
    im.SetDimension(0, d.sizes[0]);
    im.SetDimension(1, d.sizes[1]);
    if (nframes > 1)
        im.SetDimension(2, nframes);
    bool sgn = d.type == RTP_VOXEL_I16 && d.slope != 0;
    gdcm::PixelFormat pxf(d.type == RTP_VOXEL_U8 ? gdcm::PixelFormat::UINT8
                          : sgn                  ? gdcm::PixelFormat::INT16
                                                 : gdcm::PixelFormat::UINT16);
    if (sgn && d.bits_stored == 12) {
        pxf.SetBitsStored(12);
        pxf.SetHighBit(11);
    }
    if (d.rgb)
        pxf.SetSamplesPerPixel(3);
    im.SetPixelFormat(pxf);
    im.SetPhotometricInterpretation(d.rgb ? gdcm::PhotometricInterpretation::RGB
                                          : gdcm::PhotometricInterpretation::MONOCHROME2);
    im.SetTransferSyntax(gdcm::TransferSyntax::ExplicitVRLittleEndian);
    double sp[3] = {d.spacing[0], d.spacing[1], d.spacing[2]};
    im.SetSpacing(sp);
    double org[3] = {-0.5 * d.sizes[0] * d.spacing[0], -0.5 * d.sizes[1] * d.spacing[1] + z * shift,
                     (double)z * d.spacing[2]};
    im.SetOrigin(org);
    im.SetOrigin(2, org[2]); /* GDCM keeps 2 of 3 for a 2-D image otherwise */
    double c = cos(d.rotate_deg * pi / 180.0), sn = sin(d.rotate_deg * pi / 180.0);
    double dc[6] = {c, sn, 0, -sn, c, 0};
    im.SetDirectionCosines(dc);
    im.SetIntercept(sgn ? d.inter : d.type == RTP_VOXEL_I16 ? -32768.0 : 0.0);
    im.SetSlope(sgn ? d.slope : 1.0);
    size_t len = (size_t)d.sizes[0] * d.sizes[1] * stored_size(d) * nframes;
    gdcm::DataElement px(gdcm::Tag(0x7fe0, 0x0010));
    px.SetByteValue(reinterpret_cast<const char *>(frames), (uint32_t)len);
    im.SetDataElement(px);

    gdcm::DataSet &ds = wr.GetFile().GetDataSet();
    gdcm::UIDGenerator uid;
    gdcm::MediaStorage ms(
        nframes > 1 ? gdcm::MediaStorage::MultiframeGrayscaleWordSecondaryCaptureImageStorage
                    : gdcm::MediaStorage::CTImageStorage);
    if (nframes > 1 && d.type == RTP_VOXEL_U8)
        ms = gdcm::MediaStorage::MultiframeGrayscaleByteSecondaryCaptureImageStorage;
    put(ds, 0x0008, 0x0016, gdcm::VR::UI, ms.GetString());
    put(ds, 0x0008, 0x0018, gdcm::VR::UI, uid.Generate());
    put(ds, 0x0008, 0x0060, gdcm::VR::CS, nframes > 1 ? "OT" : "CT");
    put(ds, 0x0008, 0x103e, gdcm::VR::LO, w->description.c_str());
    /* patient fields a real scan has: the loader must never print them */
    put(ds, 0x0010, 0x0010, gdcm::VR::PN, "RTPARA^PHANTOM");
    put(ds, 0x0010, 0x0020, gdcm::VR::LO, "RTP-PHANTOM-0001");
    put(ds, 0x0010, 0x0030, gdcm::VR::DA, "19700101");
    put(ds, 0x0020, 0x000d, gdcm::VR::UI, w->study_uid.c_str());
    put(ds, 0x0020, 0x000e, gdcm::VR::UI, w->series_uid.c_str());
    put(ds, 0x0020, 0x0052, gdcm::VR::UI, w->frame_uid.c_str());
    char num[32];
    uint32_t inst = d.reverse_numbers ? d.sizes[2] - z : z + 1;
    snprintf(num, sizeof num, "%u", inst);
    put(ds, 0x0020, 0x0013, gdcm::VR::IS, num);
    snprintf(num, sizeof num, "%.6g", d.spacing[2]);
    put(ds, 0x0018, 0x0050, gdcm::VR::DS, num);
    if (d.tilt_deg != 0) {
        snprintf(num, sizeof num, "%.6g", d.tilt_deg);
        put(ds, 0x0018, 0x1120, gdcm::VR::DS, num);
    }

    std::string tmp = name + ".tmp";
    if (d.syntax != RTP_DICOM_SYNTAX_RAW && d.syntax != RTP_DICOM_SYNTAX_UNKNOWN) {
        gdcm::ImageChangeTransferSyntax ch;
        ch.SetTransferSyntax(gdcm::TransferSyntax(ts_of(d.syntax)));
        ch.SetInput(im);
        if (!ch.Change())
            return rtp_diag_set(diag, RTP_EUNSUP, "%s: GDCM cannot encode transfer syntax %s",
                                name.c_str(), gdcm::TransferSyntax::GetTSString(ts_of(d.syntax)));
        wr.SetImage(ch.GetOutput());
    }
    wr.SetFileName(tmp.c_str());
    if (!wr.Write()) {
        unlink(tmp.c_str());
        return rtp_diag_set(diag, RTP_EIO, "%s: GDCM cannot write it", tmp.c_str());
    }
    if (rename(tmp.c_str(), name.c_str()) != 0) {
        int e = errno;
        unlink(tmp.c_str());
        return rtp_diag_set(diag, RTP_EIO, "%s: rename from %s: %s", name.c_str(), tmp.c_str(),
                            strerror(e));
    }
    return 0;
}

struct rtp_dicom_writer *rtp_dicom_writer_open(const struct rtp_dicom_write_desc *d,
                                               struct rtp_diag *diag)
{
    if (d->rgb && d->type != RTP_VOXEL_U8) {
        rtp_diag_set(diag, RTP_EINVAL, "%s: DICOM RGB wants --type u8", d->out);
        return nullptr;
    }
    if (d->type != RTP_VOXEL_U8 && d->type != RTP_VOXEL_U16 && d->type != RTP_VOXEL_I16) {
        rtp_diag_set(diag, RTP_EINVAL, "%s: DICOM --type %s: want u8, u16 or i16", d->out,
                     rtp_voxel_name(d->type) ? rtp_voxel_name(d->type) : "?");
        return nullptr;
    }
    if (!d->multiframe && mkdir(d->out, 0777) != 0 && errno != EEXIST) {
        rtp_diag_set(diag, RTP_EIO, "%s: cannot make the folder: %s", d->out, strerror(errno));
        return nullptr;
    }
    gdcm::Trace::SetWarning(false); /* e.g. "No PhotometricInterpretation found" */
    rtp_dicom_writer *w = new (std::nothrow) rtp_dicom_writer;
    if (!w) {
        rtp_diag_set(diag, RTP_ENOMEM, "%s: DICOM writer", d->out);
        return nullptr;
    }
    try {
        w->d = *d;
        w->out = d->out;
        w->prefix = d->prefix ? d->prefix : "IM";
        w->description = d->description ? d->description : "rtp-phantom";
        gdcm::UIDGenerator uid;
        w->study_uid = uid.Generate();
        w->series_uid = d->series_uid ? d->series_uid : uid.Generate();
        w->frame_uid = uid.Generate();
        size_t slice = (size_t)d->sizes[0] * d->sizes[1] * stored_size(*d);
        w->slice.resize(slice);
        if (d->multiframe)
            w->frames.resize(slice * d->sizes[2]);
    } catch (const std::exception &e) {
        rtp_diag_set(diag, RTP_ENOMEM, "%s: DICOM writer: %s", d->out, e.what());
        delete w;
        return nullptr;
    }
    return w;
}

int rtp_dicom_writer_slice(struct rtp_dicom_writer *w, uint32_t z, const void *voxels,
                           struct rtp_diag *diag)
{
    try {
        if (w->d.multiframe) {
            to_stored(w, voxels, w->frames.data() + (size_t)z * w->slice.size());
            return 0;
        }
        to_stored(w, voxels, w->slice.data());
        char name[32];
        snprintf(name, sizeof name, "%04u.dcm", z);
        return write_file(w, w->out + "/" + w->prefix + name, z, 1, w->slice.data(), diag);
    } catch (const std::exception &e) {
        return rtp_diag_set(diag, RTP_EIO, "%s: slice %u: %s", w->out.c_str(), z, e.what());
    }
}

int rtp_dicom_writer_close(struct rtp_dicom_writer **wp, bool ok, struct rtp_diag *diag)
{
    int rc = 0;
    rtp_dicom_writer *w = wp ? *wp : nullptr;
    if (!w)
        return 0;
    try {
        if (ok && w->d.multiframe)
            rc = write_file(w, w->out, 0, w->d.sizes[2], w->frames.data(), diag);
    } catch (const std::exception &e) {
        rc = rtp_diag_set(diag, RTP_EIO, "%s: %s", w->out.c_str(), e.what());
    }
    delete w;
    *wp = nullptr;
    return rc;
}
