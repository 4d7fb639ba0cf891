/* tests/loader/mkrec: writes a small seed raw volume and a recorded-message
 * file of BRICK_REQ stimuli with the BRICK / ERROR replies they must get,
 * computed here independently of the loader (replay.sh plays it).
 * usage: loader-mkrec OUT.rtprec VOLUME.raw SESSION */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "loader/loader.h"
#include "proto/record.h"
#include "tests/loader/util.h"

#define SX 24
#define SY 20
#define SZ 16

static uint16_t vval(uint32_t x, uint32_t y, uint32_t z)
{
    return (uint16_t)(x * 1000 + y * 37 + z * 3);
}

static uint8_t enc[1 << 20];
static uint16_t packed[SX * SY * SZ];

static int put(struct rtp_rec_writer *w, uint64_t t, enum rtp_rec_dir dir, const struct rtp_msg *m)
{
    size_t len;
    struct rtp_diag d;
    if (rtp_msg_encode(m, enc, sizeof enc, &len, &d) ||
        rtp_rec_write(w, t, dir, "loader", enc, len, &d)) {
        fprintf(stderr, "loader-mkrec: %s\n", d.msg);
        return -1;
    }
    return 0;
}

int main(int argc, char **argv)
{
    if (argc != 4) {
        fprintf(stderr, "usage: loader-mkrec OUT.rtprec VOLUME.raw SESSION\n");
        return 2;
    }
    static uint16_t vox[SX * SY * SZ];
    for (uint32_t z = 0; z < SZ; z++)
        for (uint32_t y = 0; y < SY; y++)
            for (uint32_t x = 0; x < SX; x++)
                vox[x + SX * (y + SY * z)] = vval(x, y, z);
    if (tu_write_seed(argv[2], SX, SY, SZ, 16, vox))
        return 1;
    struct rtp_diag d;
    struct rtp_rec_writer *w = rtp_rec_create(argv[1], &d);
    if (!w) {
        fprintf(stderr, "loader-mkrec: %s\n", d.msg);
        return 1;
    }
    static struct rtp_msg q, a;
    int rc = 0;
    /* 1: inline, ghost 2 clamped at the x max and y min faces */
    q.type = RTP_MSG_BRICK_REQ;
    q.u.brick_req = (struct rtp_brick_req){
        .req_id = 1, .origin = {20, 0, 3}, .size = {10, 8, 4}, .ghost = 2, .xfer = RTP_XFER_INLINE};
    a.type = RTP_MSG_BRICK;
    struct rtp_brick *b = &a.u.brick;
    *b = (struct rtp_brick){.req_id = 1,
                            .xfer = RTP_XFER_INLINE,
                            .type = RTP_VOXEL_U16,
                            .origin = {18, 0, 1},
                            .size = {6, 10, 8},
                            .inner_origin = {20, 0, 3},
                            .inner_size = {4, 8, 4}};
    size_t n = 0;
    for (uint32_t z = 1; z < 9; z++)
        for (uint32_t y = 0; y < 10; y++)
            for (uint32_t x = 18; x < 24; x++)
                packed[n++] = vval(x, y, z);
    b->nbytes = 2 * n;
    b->voxels = (const uint8_t *)packed;
    rc |= put(w, 0, RTP_REC_DIR_IN, &q) | put(w, 1, RTP_REC_DIR_OUT, &a);
    /* 2: shm descriptor into the whole volume */
    q.u.brick_req = (struct rtp_brick_req){
        .req_id = 2, .origin = {0, 5, 0}, .size = {24, 5, 16}, .ghost = 3, .xfer = RTP_XFER_SHM};
    *b = (struct rtp_brick){.req_id = 2,
                            .xfer = RTP_XFER_SHM,
                            .type = RTP_VOXEL_U16,
                            .origin = {0, 2, 0},
                            .size = {24, 11, 16},
                            .inner_origin = {0, 5, 0},
                            .inner_size = {24, 5, 16}};
    snprintf(b->shm_name, sizeof b->shm_name, "/rtpara-%u-%s", (unsigned)getuid(), argv[3]);
    b->shm_size = RTP_SHM_HEADER_SIZE + 2u * SX * SY * SZ;
    b->offset = RTP_SHM_HEADER_SIZE + 2u * SX * 2;
    b->stride_y = 2u * SX;
    b->stride_z = 2u * SX * SY;
    rc |= put(w, 2, RTP_REC_DIR_IN, &q) | put(w, 3, RTP_REC_DIR_OUT, &a);
    /* 3: outside the volume */
    q.u.brick_req = (struct rtp_brick_req){
        .req_id = 3, .origin = {24, 0, 0}, .size = {1, 1, 1}, .xfer = RTP_XFER_SHM};
    memset(&a, 0, sizeof a);
    a.type = RTP_MSG_ERROR;
    a.u.error.code = RTP_ERANGE;
    a.u.error.role = RTP_ROLE_LOADER;
    snprintf(a.u.error.text, sizeof a.u.error.text,
             "BRICK_REQ 3: origin x 24 is outside the volume (sizes "
             "24x20x16)");
    rc |= put(w, 4, RTP_REC_DIR_IN, &q) | put(w, 5, RTP_REC_DIR_OUT, &a);
    if (rc) {
        rtp_rec_abort(&w);
        return 1;
    }
    return rtp_rec_close(&w, &d) ? 1 : 0;
}
