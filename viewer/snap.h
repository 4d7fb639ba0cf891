/* viewer/snap: rtp-snap, the headless viewer. Drives an orbit of frames
 * through the frame driver and writes PNG, PFM depth (and curvature),
 * stats.tsv and a summary with the median fps. */
#ifndef RTP_VIEWER_SNAP_H
#define RTP_VIEWER_SNAP_H

#include <stdbool.h>
#include <stdint.h>

#include "proto/proto.h"
#include "viewer/driver.h"

/* Zero value: defaults (out dir and endpoints are required). */
struct rtp_snap_desc {
    struct rtp_driver_desc drv;
    const char *out_dir;
    uint32_t frames; /* orbit length; 0: 1 */
    bool have_eye, have_center, have_up, have_iso;
    float eye[3], center[3], up[3];
    float fov_deg; /* 0: 45 */
    float iso;
    uint32_t nth;           /* 0: 1 */
    enum rtp_shade shade;   /* UNKNOWN: phong */
    enum rtp_filter filter; /* UNKNOWN: cubic */
    enum rtp_decomp decomp; /* UNKNOWN: screen */
    float step;             /* 0: 0.5 */
    uint32_t width, height; /* 0: 512x512 */
    bool have_region;
    uint32_t region_origin[3], region_size[3];
    uint32_t deadline_ms; /* 0: adaptive */
    int timeout_ms;       /* handshake and frame silence; 0: 30000 */
    bool no_files;        /* write nothing, the summary only */
    bool no_images;       /* write stats.tsv only (benchmarks) */
    int verbose;          /* 1: a line per frame on stdout */
};

/* Runs the orbit. Returns 0 or a negative code, diag naming the stage,
 * file or flag at fault. */
int rtp_snap_run(const struct rtp_snap_desc *desc, struct rtp_diag *diag);

/* Image files, written atomically (path.tmp, then rename). rows top first.
 * PNG: RGB 8-bit from BGR pixels. PFM: "Pf" (1 channel) or "PF" (3),
 * little-endian (scale -1), rows bottom to top as PFM requires. */
int rtp_snap_write_png(const char *path, const uint8_t *bgr, uint32_t w, uint32_t h,
                       uint8_t *rgb_scratch, struct rtp_diag *diag);
int rtp_snap_write_pfm(const char *path, const float *px, uint32_t w, uint32_t h, int channels,
                       struct rtp_diag *diag);

#endif
