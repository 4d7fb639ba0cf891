/* rtp-phantom's DICOM writer (tools/phantom/write_dicom.cpp, through GDCM):
 * a series of one file per slice, or one multi-frame file, uncompressed or
 * in a lossless compressed syntax, with knobs that make the loader's test
 * cases (InstanceNumber order, gantry tilt, a second series). */
#ifndef RTP_TOOLS_PHANTOM_DICOM_WRITER_H
#define RTP_TOOLS_PHANTOM_DICOM_WRITER_H

#include <stdbool.h>
#include <stdint.h>

#include "proto/proto.h"

#ifdef __cplusplus
extern "C" {
#endif

enum rtp_dicom_syntax {
    RTP_DICOM_SYNTAX_UNKNOWN = 0,
    RTP_DICOM_SYNTAX_RAW,    /* explicit VR little endian */
    RTP_DICOM_SYNTAX_RLE,    /* RLE lossless */
    RTP_DICOM_SYNTAX_JPEG,   /* JPEG lossless, process 14 SV1 */
    RTP_DICOM_SYNTAX_JPEGLS, /* JPEG-LS lossless */
    RTP_DICOM_SYNTAX_J2K,    /* JPEG 2000 lossless */
    RTP_DICOM_SYNTAX_COUNT
};

/* "raw", "rle", "jpeg-lossless", "jpegls", "j2k"; COUNT for anything else. */
enum rtp_dicom_syntax rtp_dicom_syntax_parse(const char *s);

struct rtp_dicom_write_desc {
    const char *out;              /* a folder (made if missing; other files in it
                                   * stay) or, with multiframe, one file */
    bool multiframe;              /* one file of sizes[2] frames */
    uint32_t sizes[3];            /* columns, rows, slices */
    enum rtp_voxel type;          /* U8, U16 or I16 (stored as u16 + 32768 with
                                   * RescaleIntercept -32768, unless slope) */
    double spacing[3];            /* PixelSpacing (x, y) and the slice step */
    enum rtp_dicom_syntax syntax; /* UNKNOWN: RAW */
    const char *prefix;           /* slice files PREFIX%04u.dcm; NULL: "IM" */
    bool reverse_numbers;         /* InstanceNumber counts down as z goes up */
    double tilt_deg;              /* gantry tilt: slice k moves k*step*tan(tilt) along y */
    double rotate_deg;            /* rows and columns turned about the normal (z) */
    bool rgb;                     /* u8 only: RGB, each sample the voxel (refused by
                                   * the loader) */
    const char *description;      /* SeriesDescription; NULL: "rtp-phantom" */
    const char *series_uid;       /* SeriesInstanceUID; NULL: a new one */
    double slope, inter;          /* slope != 0 (i16 only): stored signed (PixelRepresentation
                                   * 1) as round((v - inter) / slope), clamped */
    unsigned bits_stored;         /* with slope: 12 stores 12-bit two's complement
                                   * with 1010 in the 4 unused high bits; 0: 16 */
};

struct rtp_dicom_writer;

/* Starts a series (new Study/Series UIDs). NULL with diag on a bad desc or
 * when the folder cannot be made. */
struct rtp_dicom_writer *rtp_dicom_writer_open(const struct rtp_dicom_write_desc *d,
                                               struct rtp_diag *diag);
/* Writes slice z (sizes[0]*sizes[1] voxels of desc->type, host order): one
 * file now, or kept for the multi-frame file. 0 or RTP_E* with diag. */
int rtp_dicom_writer_slice(struct rtp_dicom_writer *w, uint32_t z, const void *voxels,
                           struct rtp_diag *diag);
/* Finishes (the multi-frame file is written here) and frees *w (NULL-safe,
 * sets it to NULL); ok false: drop what is unfinished. 0 or RTP_E*. */
int rtp_dicom_writer_close(struct rtp_dicom_writer **w, bool ok, struct rtp_diag *diag);

#ifdef __cplusplus
}
#endif

#endif
