/* viewer/snap: rtp-snap, the headless viewer. Drives an orbit of frames
 * through the frame driver and writes PNG, PFM depth (and curvature),
 * stats.tsv and a summary with the median fps. */
#ifndef RTP_VIEWER_SNAP_H
#define RTP_VIEWER_SNAP_H

#include <stdbool.h>
#include <stdint.h>

#include "proto/proto.h"
#include "viewer/driver.h"
#include "viewer/view.h"

/* Zero value: defaults (out dir and endpoints are required). */
struct rtp_snap_desc {
    /* the flags rtp-viewer shares (viewer/view.h): endpoints, ranks, the
     * first view, deadline, handshake limit (also the longest silence
     * between frames when given; else that is 60 s), frames in flight
     * (0: RTP_VIEW_IN_FLIGHT) */
    struct rtp_view_opts view;
    const char *out_dir; /* required unless no_files */
    uint32_t frames;     /* orbit length; 0: 1 */
    bool have_up;
    float up[3];    /* up vector and orbit axis; unset: +Z */
    bool no_files;  /* write nothing, the summary only */
    bool no_images; /* write stats.tsv only (benchmarks) */
};

/* Runs the orbit. Returns 0 or a negative code, diag naming the stage,
 * file or flag at fault. */
int rtp_snap_run(const struct rtp_snap_desc *desc, struct rtp_diag *diag);

#endif
