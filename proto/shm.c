/* proto/shm: writing and checking the shared-memory segment's header
 * (proto/shm.h): the loader writes it with rtp_shm_header_init, every
 * reader checks it with rtp_shm_header_check before touching a voxel. */
#include "proto/shm.h"

#include <assert.h>
#include <string.h>

uint64_t rtp_shm_segment_size(const uint32_t sizes[3], enum rtp_voxel type)
{
    assert(sizes && rtp_voxel_size(type) != 0);
    assert(sizes[0] <= RTP_VOLUME_DIM_MAX && sizes[1] <= RTP_VOLUME_DIM_MAX &&
           sizes[2] <= RTP_VOLUME_DIM_MAX);
    return RTP_SHM_HEADER_SIZE + (uint64_t)sizes[0] * sizes[1] * sizes[2] * rtp_voxel_size(type);
}

void rtp_shm_header_init(struct rtp_shm_header *h, const uint32_t sizes[3], enum rtp_voxel type,
                         uint64_t generation)
{
    assert(h);
    uint64_t segment_size = rtp_shm_segment_size(sizes, type);
    size_t vs = rtp_voxel_size(type);
    memset(h, 0, sizeof *h);
    memcpy(h->magic, RTP_SHM_MAGIC, sizeof h->magic);
    h->version = RTP_SHM_VERSION;
    h->header_size = RTP_SHM_HEADER_SIZE;
    h->segment_size = segment_size;
    h->type = (uint32_t)type;
    memcpy(h->sizes, sizes, sizeof h->sizes);
    h->voxel_size = (uint32_t)vs;
    h->stride_y = (uint64_t)sizes[0] * vs;
    h->stride_z = (uint64_t)sizes[0] * sizes[1] * vs;
    h->generation = generation;
    h->ready = 0;
}

bool rtp_shm_header_magic_ok(const struct rtp_shm_header *h)
{
    assert(h);
    return memcmp(h->magic, RTP_SHM_MAGIC, sizeof h->magic) == 0;
}

/* The 8 magic bytes for a message: printable ASCII as is, others \xNN. */
static const char *magic_str(const char magic[8], char out[33])
{
    size_t n = 0;
    for (int i = 0; i < 8; i++) {
        unsigned char c = (unsigned char)magic[i];
        if (c >= 0x20 && c < 0x7f && c != '\\') {
            out[n++] = (char)c;
        } else {
            static const char hex[] = "0123456789abcdef";
            out[n++] = '\\';
            out[n++] = 'x';
            out[n++] = hex[c >> 4];
            out[n++] = hex[c & 15];
        }
    }
    out[n] = 0;
    return out;
}

int rtp_shm_header_check(const struct rtp_shm_header *h, uint64_t mapped_bytes, const char *name,
                         const uint32_t sizes[3], enum rtp_voxel type, struct rtp_diag *diag)
{
    assert(h && name);
    char mstr[33];
    if (mapped_bytes < RTP_SHM_HEADER_SIZE)
        return rtp_diag_set(diag, RTP_ETRUNC,
                            "shared memory %s: %llu bytes mapped, less than the %u-byte header",
                            name, (unsigned long long)mapped_bytes, RTP_SHM_HEADER_SIZE);
    if (!rtp_shm_header_magic_ok(h))
        return rtp_diag_set(diag, RTP_EMAGIC, "shared memory %s: magic '%s', want '%s'", name,
                            magic_str(h->magic, mstr), RTP_SHM_MAGIC);
    if (h->version != RTP_SHM_VERSION)
        return rtp_diag_set(diag, RTP_EVERSION, "shared memory %s: version %u, want %u", name,
                            h->version, RTP_SHM_VERSION);
    if (h->header_size != RTP_SHM_HEADER_SIZE)
        return rtp_diag_set(diag, RTP_ERANGE, "shared memory %s: header_size %u, want %u", name,
                            h->header_size, RTP_SHM_HEADER_SIZE);
    size_t vs = h->type < RTP_VOXEL_COUNT ? rtp_voxel_size((enum rtp_voxel)h->type) : 0;
    if (vs == 0)
        return rtp_diag_set(diag, RTP_EUNSUP,
                            "shared memory %s: type %u unknown: want u8, i8, u16, i16 or f32", name,
                            h->type);
    if (h->voxel_size != vs)
        return rtp_diag_set(diag, RTP_ERANGE,
                            "shared memory %s: voxel_size %u, but type %s has %zu-byte voxels",
                            name, h->voxel_size, rtp_voxel_name((int)h->type), vs);
    const uint32_t *s = h->sizes;
    for (int i = 0; i < 3; i++)
        if (s[i] == 0 || s[i] > RTP_VOLUME_DIM_MAX)
            return rtp_diag_set(diag, RTP_ERANGE,
                                "shared memory %s: sizes %ux%ux%u: %c size %u is outside 1..%d",
                                name, s[0], s[1], s[2], "xyz"[i], s[i], RTP_VOLUME_DIM_MAX);
    uint64_t sy = (uint64_t)s[0] * vs, sz = sy * s[1];
    if (h->stride_y != sy || h->stride_z != sz)
        return rtp_diag_set(diag, RTP_ERANGE,
                            "shared memory %s: stride_y %llu stride_z %llu, want %llu and %llu "
                            "for sizes %ux%ux%u of %s",
                            name, (unsigned long long)h->stride_y, (unsigned long long)h->stride_z,
                            (unsigned long long)sy, (unsigned long long)sz, s[0], s[1], s[2],
                            rtp_voxel_name((int)h->type));
    uint64_t need = RTP_SHM_HEADER_SIZE + sz * s[2];
    if (h->segment_size < need)
        return rtp_diag_set(diag, RTP_ERANGE,
                            "shared memory %s: sizes %ux%ux%u of %s need %llu bytes with the "
                            "header but segment_size is %llu",
                            name, s[0], s[1], s[2], rtp_voxel_name((int)h->type),
                            (unsigned long long)need, (unsigned long long)h->segment_size);
    if (h->segment_size > mapped_bytes)
        return rtp_diag_set(diag, RTP_ERANGE,
                            "shared memory %s: segment_size %llu but only %llu bytes mapped", name,
                            (unsigned long long)h->segment_size, (unsigned long long)mapped_bytes);
    if (h->ready != 1)
        return rtp_diag_set(diag, RTP_ESHM,
                            "shared memory %s: ready %u: the loader has not finished writing it",
                            name, h->ready);
    if (sizes && (s[0] != sizes[0] || s[1] != sizes[1] || s[2] != sizes[2]))
        return rtp_diag_set(diag, RTP_ERANGE, "shared memory %s: sizes %ux%ux%u, want %ux%ux%u",
                            name, s[0], s[1], s[2], sizes[0], sizes[1], sizes[2]);
    if (type != RTP_VOXEL_UNKNOWN && h->type != (uint32_t)type)
        return rtp_diag_set(diag, RTP_ERANGE, "shared memory %s: type %s, want %s", name,
                            rtp_voxel_name((int)h->type), rtp_voxel_name(type));
    return 0;
}
