/* tests/raycaster/rc_fixture: shared helpers of the ray-caster tests:
 * phantom volumes in a served voxel type, FRAME_REQs, bricks with ghosts,
 * and the comparison of a rendering with the reference renderer. */
#ifndef RTP_TESTS_RC_FIXTURE_H
#define RTP_TESTS_RC_FIXTURE_H

#include <stdbool.h>
#include <stdint.h>

#include "proto/proto.h"
#include "raycaster/raycaster.h"
#include "tests/lib/ref.h"
#include "tools/phantom/phantom.h"

struct rcf_vol {
    enum rtp_voxel type;
    uint32_t sizes[3];
    float spacing[3];
    void *vox;            /* served voxels */
    float *norm;          /* the same as the shaders see them (ref input) */
    double scale, offset; /* data = offset + scale * served */
    struct rtp_phantom_truth truth;
};

/* Makes a phantom and quantizes it to type over [truth.lo, truth.hi]. */
int rcf_make(struct rcf_vol *v, const struct rtp_phantom_desc *pd, enum rtp_voxel type);
void rcf_free(struct rcf_vol *v);

/* Uploads the box origin+size with `ghost` voxels around it (clamped). */
int rcf_upload(struct rtp_rc *rc, const struct rcf_vol *v, const uint32_t origin[3],
               const uint32_t size[3], uint32_t ghost);
int rcf_upload_whole(struct rtp_rc *rc, const struct rcf_vol *v);

/* A FRAME_REQ looking at the volume centre from direction dir (world,
 * any length) at `dist` times the volume diagonal. */
void rcf_frame(struct rtp_frame_req *fr, const struct rcf_vol *v, uint32_t w, uint32_t h,
               const double dir[3], double dist, double iso, enum rtp_shade shade);

struct rcf_cmp {
    uint32_t pixels;
    uint32_t hit_mismatch; /* hit in one, not the other */
    uint32_t both;         /* hit in both */
    double depth_max;      /* max |depth - ref|, over both */
    uint32_t depth_bad;    /* over the tolerance */
    uint32_t chan_bad;     /* colour channels off by more than tol */
    uint32_t chan_total;
    double chan_max;
};

/* Compares w*h pixels of one layer (colour tol in 1/255 steps). */
void rcf_compare(struct rcf_cmp *c, const uint8_t *bgr, const float *depth, const uint8_t *rbgr,
                 const float *rdepth, uint32_t n, double depth_tol, int chan_tol);

/* Renders with the reference: whole image (brick NULL) or a brick's owned
 * hits; outputs nlayers layers like a framelet. */
int rcf_ref(const struct rtp_frame_req *fr, const struct rcf_vol *v, const uint32_t *brick_box,
            uint32_t nlayers, uint8_t *bgr, float *depth, float *curv);
/* The same, and for a brick of several surfaces the surf plane (nlayers
 * layers; RTP_SURF_NONE: no hit) when surf is not NULL. */
int rcf_ref_surf(const struct rtp_frame_req *fr, const struct rcf_vol *v, const uint32_t *brick_box,
                 uint32_t nlayers, uint8_t *bgr, float *depth, float *curv, uint8_t *surf);

/* Pastes the framelet rectangle of out (all its layers) into whole-image
 * layers of w x h: bgr (w*h*3 per layer), depth (w*h per layer) and, when
 * curv is not NULL and out has curvature, curv (w*h*2 per layer); pixels
 * outside the rectangle get "no hit" (+inf, black, 0). */
void rcf_paste(const struct rtp_rc_out *out, uint32_t w, uint32_t h, uint8_t *bgr, float *depth,
               float *curv);

/* |region diagonal| of a whole-volume FRAME_REQ, world units. */
double rcf_diag(const struct rcf_vol *v);

/* Creates the renderer or exits with a "not ok" line. */
struct rtp_rc *rcf_rc(bool count_fetches);

#endif
