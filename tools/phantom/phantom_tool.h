/* rtp-phantom: writes a synthetic volume of tools/phantom/phantom.h to a file
 * (.dat seed raw, .raw, .nrrd, .nhdr, .nii, .nii.gz, MetaImage .mha and .mhd,
 * DICOM), atomically. */
#ifndef RTP_TOOLS_PHANTOM_TOOL_H
#define RTP_TOOLS_PHANTOM_TOOL_H

#include <stdbool.h>

#include "proto/proto.h"
#include "tools/phantom/dicom_writer.h"
#include "tools/phantom/phantom.h"

enum rtp_phantom_format {
    RTP_PFMT_UNKNOWN = 0,
    RTP_PFMT_DAT,   /* seed raw: 3 x u16 LE sizes, u8 bits, voxels */
    RTP_PFMT_RAW,   /* voxels only, little-endian, x fastest */
    RTP_PFMT_NRRD,  /* attached header */
    RTP_PFMT_NHDR,  /* detached header + NAME.raw[.gz] */
    RTP_PFMT_NII,   /* NIfTI-1 single file */
    RTP_PFMT_NIIGZ, /* NIfTI-1 single file, gzip'd */
    RTP_PFMT_MHA,   /* MetaImage, attached voxels (zlib with --gzip) */
    RTP_PFMT_MHD,   /* MetaImage header + NAME.raw (.zraw), or slice files */
    RTP_PFMT_DICOM, /* DIR/: a DICOM series, one file per slice */
    RTP_PFMT_DCM,   /* .dcm: one multi-frame DICOM file */
    RTP_PFMT_COUNT
};

/* Zero value: defaults (u16, range from the kind, raw encoding). */
struct rtp_phantom_tool_desc {
    struct rtp_phantom_desc phantom;
    enum rtp_voxel type; /* U8, U16, I16, F32; UNKNOWN: U16 */
    const char *out;     /* required; the extension picks the format */
    bool gzip;           /* .nrrd/.nhdr: gzip encoding; .mha/.mhd: zlib
                          * (CompressedData = True) */
    bool list;           /* .mhd: ElementDataFile = LIST, one file per
                          * z-slice, NAME.NNNN.raw (.zraw) */
    bool have_range;     /* else: [0,1], head [0,4095] for u8 and the
                          * CT values as they are for u16/i16 */
    double range[2];     /* value range mapped onto [0, type max] */
    bool quiet;          /* no summary line on stdout */
    unsigned threads;    /* generating threads; 0: the online CPUs, at
                          * most RTP_PHANTOM_THREADS_MAX */
    /* DICOM (DIR/ or .dcm): out, multiframe, sizes, type and spacing come
     * from the fields above; the rest from here */
    struct rtp_dicom_write_desc dicom;
};

#define RTP_PHANTOM_THREADS_MAX 64

/* The format of a file name by its extension; UNKNOWN if none fits. */
enum rtp_phantom_format rtp_phantom_format_of(const char *path);

/* Generates and writes. Returns 0 or a negative RTP_E* code with diag
 * naming the file, the field and the value. */
int rtp_phantom_tool_run(const struct rtp_phantom_tool_desc *d, struct rtp_diag *diag);

#endif
