/* viewer/writer: rtp-snap's file writer, a thread with a bounded queue of
 * frame buffers, so PNG compression and PFM writes overlap the next frames
 * instead of delaying their requests. */
#ifndef RTP_VIEWER_WRITER_H
#define RTP_VIEWER_WRITER_H

#include <stdbool.h>
#include <stdint.h>

#include "proto/proto.h"

/* Frames queued at most: one being written, one waiting. A 512x512 frame's
 * PNG (zlib level 1) and depth PFM take about 14 + 5 ms here (2 cores,
 * measured on a synthetic frame), a fifth of a frame of 2 raycasters: on
 * the orbit's thread they held up the poll for the next frame. */
#define RTP_WRITER_SLOTS 2

/* Zero value: nothing useful; out_dir, width and height are required. */
struct rtp_writer_desc {
    const char *out_dir;    /* frame-NNNN.png, frame-NNNN.pfm go here */
    uint32_t width, height; /* the largest frame accepted */
    bool curv;              /* also frame-NNNN-curv.pfm (--shade curvature-raw) */
};

struct rtp_writer;

/* Allocates RTP_WRITER_SLOTS buffers of width x height and starts the
 * thread (all signals blocked in it: they stay the main thread's). NULL
 * with diag set when memory or the thread cannot be had. */
struct rtp_writer *rtp_writer_create(const struct rtp_writer_desc *desc, struct rtp_diag *diag);

/* Copies frame f (written as number idx) into a free buffer, waiting while
 * every buffer is queued, and returns; the caller's f may then go. Returns
 * 0, RTP_ERANGE when f is larger than the desc's size, or the first error
 * the thread met (diag naming the file); after an error nothing more is
 * written. */
int rtp_writer_put(struct rtp_writer *w, uint32_t idx, const struct rtp_frame *f,
                   struct rtp_diag *diag);

/* Waits until every queued frame is written, stops the thread and frees
 * everything. Returns 0 or the first write error (diag naming the file).
 * NULL-safe; sets *w = NULL. */
int rtp_writer_finish(struct rtp_writer **w, struct rtp_diag *diag);

#endif
