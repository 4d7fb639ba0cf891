/* proto/shm: the contract between the loader, which writes a shared-memory
 * segment, and its readers (raycasters): the header page in front of the
 * voxels, pinned byte for byte, and the one check every reader runs on it.
 * Layout in docs/LOADER.md ("Shared memory"). */
#ifndef RTP_PROTO_SHM_H
#define RTP_PROTO_SHM_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "proto/proto.h"

/* The segment: a 4096-byte header page (struct rtp_shm_header, host byte
 * order) followed by the served volume, x fastest. */
#define RTP_SHM_MAGIC "RTPSHM01"
#define RTP_SHM_VERSION 1u
#define RTP_SHM_HEADER_SIZE 4096u

struct rtp_shm_header {
    char magic[8];         /* RTP_SHM_MAGIC, no NUL */
    uint32_t version;      /* RTP_SHM_VERSION */
    uint32_t header_size;  /* RTP_SHM_HEADER_SIZE: voxels start here */
    uint64_t segment_size; /* whole segment, bytes */
    uint64_t creator_pid;
    uint64_t creator_start; /* /proc/<pid>/stat starttime, 0 if unknown */
    uint32_t uid;
    uint32_t type; /* enum rtp_voxel of the voxels */
    uint32_t sizes[3];
    uint32_t voxel_size;
    uint64_t stride_y; /* bytes */
    uint64_t stride_z;
    uint64_t generation;
    uint32_t ready; /* 1 once every voxel is written */
    uint32_t reserved;
};

/* The layout docs/LOADER.md gives; a reader in another language relies on it. */
_Static_assert(sizeof(struct rtp_shm_header) == 96, "shm header: 96 bytes");
_Static_assert(sizeof(struct rtp_shm_header) <= RTP_SHM_HEADER_SIZE, "shm header fits its page");
_Static_assert(offsetof(struct rtp_shm_header, magic) == 0, "shm header: magic at 0");
_Static_assert(offsetof(struct rtp_shm_header, version) == 8, "shm header: version at 8");
_Static_assert(offsetof(struct rtp_shm_header, header_size) == 12, "shm header: header_size at 12");
_Static_assert(offsetof(struct rtp_shm_header, segment_size) == 16,
               "shm header: segment_size at 16");
_Static_assert(offsetof(struct rtp_shm_header, creator_pid) == 24, "shm header: creator_pid at 24");
_Static_assert(offsetof(struct rtp_shm_header, creator_start) == 32,
               "shm header: creator_start at 32");
_Static_assert(offsetof(struct rtp_shm_header, uid) == 40, "shm header: uid at 40");
_Static_assert(offsetof(struct rtp_shm_header, type) == 44, "shm header: type at 44");
_Static_assert(offsetof(struct rtp_shm_header, sizes) == 48, "shm header: sizes at 48");
_Static_assert(offsetof(struct rtp_shm_header, voxel_size) == 60, "shm header: voxel_size at 60");
_Static_assert(offsetof(struct rtp_shm_header, stride_y) == 64, "shm header: stride_y at 64");
_Static_assert(offsetof(struct rtp_shm_header, stride_z) == 72, "shm header: stride_z at 72");
_Static_assert(offsetof(struct rtp_shm_header, generation) == 80, "shm header: generation at 80");
_Static_assert(offsetof(struct rtp_shm_header, ready) == 88, "shm header: ready at 88");
_Static_assert(offsetof(struct rtp_shm_header, reserved) == 92, "shm header: reserved at 92");

/* Bytes of a segment holding sizes voxels of type: the header page and the
 * voxels. The caller passes a known type and sizes within
 * RTP_VOLUME_DIM_MAX (asserted). */
uint64_t rtp_shm_segment_size(const uint32_t sizes[3], enum rtp_voxel type);

/* Writes the header of a new segment of sizes voxels of type into *h:
 * magic, version, header_size, segment_size, type, sizes, voxel_size,
 * strides and generation; ready = 0, reserved = 0. The creator fields
 * (creator_pid, creator_start, uid) are zero for the writer to fill in.
 * Same preconditions as rtp_shm_segment_size. */
void rtp_shm_header_init(struct rtp_shm_header *h, const uint32_t sizes[3], enum rtp_voxel type,
                         uint64_t generation);

/* True when h starts with RTP_SHM_MAGIC: a segment of rtpara's, ready or
 * not (what the loader's reaper looks for). h points at a readable header. */
bool rtp_shm_header_magic_ok(const struct rtp_shm_header *h);

/* Checks the header at the start of a mapping of mapped_bytes bytes of the
 * segment called name before a reader touches a voxel: the mapping holds
 * the header page; magic, version and header_size; a known type whose
 * voxel_size it gives; sizes within 1..RTP_VOLUME_DIM_MAX; strides of a
 * dense x-fastest volume; the voxels within segment_size and segment_size
 * within the mapping; ready == 1. Then, when given, what the reader was
 * told: sizes (NULL: not compared) and type (RTP_VOXEL_UNKNOWN: not
 * compared). h is read only after mapped_bytes says it is mapped. Bytes
 * from another process: never asserted. Returns 0, or RTP_ETRUNC,
 * RTP_EMAGIC, RTP_EVERSION, RTP_EUNSUP (type), RTP_ERANGE (sizes, strides,
 * a mismatch) or RTP_ESHM (not ready), with diag naming the segment, the
 * field and the value. */
int rtp_shm_header_check(const struct rtp_shm_header *h, uint64_t mapped_bytes, const char *name,
                         const uint32_t sizes[3], enum rtp_voxel type, struct rtp_diag *diag);

#endif
