/* raycaster/skip: min-max block grid for empty-space skipping (skip.c).
 * Internal to the raycaster; the shader reads cells as an R8UI texture. */
#ifndef RTP_RAYCASTER_SKIP_H
#define RTP_RAYCASTER_SKIP_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "proto/proto.h"

enum {
    RTP_SKIP_ACTIVE = 0,  /* may contain the isovalue: evaluate */
    RTP_SKIP_BELOW = 1,   /* every point's value < iso */
    RTP_SKIP_ABOVE = 2,   /* every point's value >= iso */
    RTP_SKIP_BETWEEN = 3, /* two isovalues: every value strictly between them */
};

struct rtp_skip {
    uint32_t block;   /* B, voxels */
    uint32_t dims[3]; /* blocks per axis */
    float *mm;        /* min, max per block (during the build also the max
                       * |difference| along x, y, z: 5 floats per block) */
    size_t mm_cap;
    uint8_t *cells; /* (distance << 2) | class per block */
    float *lip;     /* bounds of |df/dx|, |df/dy|, |df/dz|, 0 per block
                     * (the raycaster frees it once uploaded) */
    size_t lip_cap;
    size_t cells_cap;
    float *row, *xmm; /* scratch of the build */
    size_t row_cap, xmm_cap;
    uint8_t *dpad; /* scratch of the classification: padded distances */
    size_t dpad_cap;
    float absmax;             /* largest |value| of the brick */
    float iso;                /* isovalue of cells (the lowest of isos) */
    float isos[RTP_SURF_MAX]; /* the isovalues of cells, ascending */
    uint32_t niso;
    bool iso_valid;
    size_t nactive;
};

/* Builds the min-max grid over a box of size[] voxels (strides in bytes);
 * norm converts a voxel to texture units. Buffers grow, never shrink. */
int rtp_skip_build(struct rtp_skip *s, const void *voxels, enum rtp_voxel type, size_t stride_y,
                   size_t stride_z, const uint32_t size[3], uint32_t block, float norm);
/* Classifies every block against iso (texture units) and computes the
 * Chebyshev distances. */
int rtp_skip_classify(struct rtp_skip *s, float iso);
/* The same for n isovalues (ascending, n <= RTP_SURF_MAX): a block is
 * BELOW when its max lies under the lowest, ABOVE when its min lies over
 * the highest, with n = 2 BETWEEN when its range lies strictly between
 * the two, else ACTIVE (with n > 2 also a block between two isovalues
 * that contains neither: evaluated, never skipped, so skipping stays exact
 * with two bits per block). n 0: every block BELOW. */
int rtp_skip_classify_n(struct rtp_skip *s, const float *isos, uint32_t n);
void rtp_skip_free(struct rtp_skip *s);

#endif
