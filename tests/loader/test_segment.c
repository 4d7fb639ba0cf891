/* test-loader-segment: the shared-memory contract (proto/shm.h) —
 * a header the loader writes passes the readers' check, and forged headers
 * (bad magic, not ready, sizes beyond the segment, wrong type, ...) are
 * refused with the segment, the field and the value named. */
#include <stdio.h>
#include <string.h>
#include <unistd.h>

#include "loader/loader.h"
#include "proto/shm.h"
#include "tests/loader/util.h"
#include "tests/tap.h"

#define NAME "/rtpara-test-forged"
#define SX 6
#define SY 5
#define SZ 4
#define SEG (RTP_SHM_HEADER_SIZE + 2u * SX * SY * SZ) /* u16 voxels */

static _Alignas(64) uint8_t seg[SEG];
static const uint32_t sizes[3] = {SX, SY, SZ};

/* A valid header of a ready u16 segment in seg; returns it for forging. */
static struct rtp_shm_header *fresh(void)
{
    struct rtp_shm_header *h = (struct rtp_shm_header *)seg;
    memset(seg, 0, sizeof seg);
    rtp_shm_header_init(h, sizes, RTP_VOXEL_U16, 42);
    h->ready = 1;
    return h;
}

/* Checks seg (mapped bytes given) and expects code with every string. */
static void refused(const char *what, uint64_t mapped, const uint32_t *want_sizes,
                    enum rtp_voxel want_type, int code, const char *s1, const char *s2)
{
    struct rtp_diag d = {{0}};
    int rc = rtp_shm_header_check((const struct rtp_shm_header *)seg, mapped, NAME, want_sizes,
                                  want_type, &d);
    tap_ok(rc == code && tu_diag_has(&d, NAME, s1, s2, TU_END), "%s: %s (rc %d, want %d): %s", what,
           rtp_strerror(rc), rc, code, d.msg);
}

static void test_layout(void)
{
    struct rtp_shm_header *h = fresh();
    tap_ok(memcmp(seg, "RTPSHM01", 8) == 0, "init: magic at byte 0");
    uint32_t u32;
    uint64_t u64;
    memcpy(&u32, seg + 12, 4);
    tap_ok(u32 == 4096, "init: header_size 4096 at byte 12");
    memcpy(&u64, seg + 16, 8);
    tap_ok(u64 == SEG, "init: segment_size %llu at byte 16", (unsigned long long)u64);
    memcpy(&u32, seg + 60, 4);
    tap_ok(u32 == 2, "init: voxel_size 2 at byte 60");
    memcpy(&u64, seg + 72, 8);
    tap_ok(u64 == 2u * SX * SY, "init: stride_z at byte 72");
    memcpy(&u64, seg + 80, 8);
    tap_ok(u64 == 42, "init: generation at byte 80");
    h->ready = 0;
    tap_ok(h->creator_pid == 0 && h->uid == 0 && h->reserved == 0,
           "init: creator fields and reserved left 0");
    tap_ok(rtp_shm_segment_size(sizes, RTP_VOXEL_F32) == RTP_SHM_HEADER_SIZE + 4u * SX * SY * SZ,
           "segment size: header page and voxels");
}

static void test_accepts(void)
{
    struct rtp_diag d = {{0}};
    const struct rtp_shm_header *h = fresh();
    tap_ok(rtp_shm_header_check(h, SEG, NAME, sizes, RTP_VOXEL_U16, &d) == 0,
           "a ready header with matching sizes and type passes: %s", d.msg);
    tap_ok(rtp_shm_header_check(h, SEG, NAME, NULL, RTP_VOXEL_UNKNOWN, &d) == 0,
           "no expectations: passes");
    tap_ok(rtp_shm_header_check(h, SEG + 4096, NAME, sizes, RTP_VOXEL_U16, &d) == 0,
           "a mapping larger than the segment passes");
}

static void test_forged(void)
{
    struct rtp_shm_header *h;

    fresh();
    refused("mapping shorter than the header", 100, sizes, RTP_VOXEL_U16, RTP_ETRUNC,
            "100 bytes mapped", "4096-byte header");

    h = fresh();
    memcpy(h->magic, "RTPSHM02", 8);
    refused("bad magic", SEG, sizes, RTP_VOXEL_U16, RTP_EMAGIC, "magic 'RTPSHM02'", "RTPSHM01");
    h = fresh();
    memset(h->magic, 0, 8);
    refused("zero magic", SEG, sizes, RTP_VOXEL_U16, RTP_EMAGIC, "magic '\\x00", "RTPSHM01");

    h = fresh();
    h->version = 2;
    refused("version", SEG, sizes, RTP_VOXEL_U16, RTP_EVERSION, "version 2", "want 1");

    h = fresh();
    h->header_size = 96;
    refused("header_size", SEG, sizes, RTP_VOXEL_U16, RTP_ERANGE, "header_size 96", "want 4096");

    h = fresh();
    h->ready = 0;
    refused("not ready", SEG, sizes, RTP_VOXEL_U16, RTP_ESHM, "ready 0", "not finished");
    h = fresh();
    h->ready = 7;
    refused("ready neither 0 nor 1", SEG, sizes, RTP_VOXEL_U16, RTP_ESHM, "ready 7",
            "not finished");

    h = fresh();
    h->sizes[2] = SZ + 1;
    refused("sizes larger than the segment", SEG, NULL, RTP_VOXEL_UNKNOWN, RTP_ERANGE,
            "need 4396 bytes", "segment_size is 4336");
    h = fresh();
    h->segment_size = SEG + 1;
    refused("segment_size larger than the mapping", SEG, sizes, RTP_VOXEL_U16, RTP_ERANGE,
            "segment_size 4337", "4336 bytes mapped");
    h = fresh();
    h->sizes[0] = 0;
    refused("x size 0", SEG, sizes, RTP_VOXEL_U16, RTP_ERANGE, "sizes 0x5x4", "x size 0");
    h = fresh();
    h->sizes[1] = 70000;
    refused("y size beyond the limit", SEG, sizes, RTP_VOXEL_U16, RTP_ERANGE, "y size 70000",
            "1..16384");
    h = fresh();
    h->stride_y += 2;
    refused("stride_y", SEG, sizes, RTP_VOXEL_U16, RTP_ERANGE, "stride_y 14", "want 12");
    h = fresh();
    h->stride_z = 1;
    refused("stride_z", SEG, sizes, RTP_VOXEL_U16, RTP_ERANGE, "stride_z 1", "want 12 and 60");

    h = fresh();
    h->type = 99;
    refused("unknown type", SEG, sizes, RTP_VOXEL_U16, RTP_EUNSUP, "type 99", "unknown");
    h = fresh();
    h->type = RTP_VOXEL_UNKNOWN;
    refused("type 0", SEG, sizes, RTP_VOXEL_U16, RTP_EUNSUP, "type 0", "unknown");
    h = fresh();
    h->type = RTP_VOXEL_F32;
    refused("type and voxel_size disagree", SEG, sizes, RTP_VOXEL_U16, RTP_ERANGE, "voxel_size 2",
            "f32 has 4-byte");
    h = fresh();
    h->type = RTP_VOXEL_I16;
    refused("type other than the reader's", SEG, sizes, RTP_VOXEL_U16, RTP_ERANGE, "type i16",
            "want u16");
    const uint32_t other[3] = {SX, SY, SZ + 1};
    fresh();
    refused("sizes other than the reader's", SEG, other, RTP_VOXEL_U16, RTP_ERANGE, "sizes 6x5x4",
            "want 6x5x5");
}

/* The loader's own segment: refused until ready, then accepted. */
static void test_loader_segment(void)
{
    struct rtp_shm shm;
    struct rtp_diag d = {{0}};
    char session[32];
    snprintf(session, sizeof session, "test-shmhdr-%d", (int)getpid());
    int rc = rtp_shm_create(&shm, session, sizes, RTP_VOXEL_U16, 7, &d);
    if (!tap_ok(rc == 0, "loader creates a segment: %s", d.msg)) {
        rtp_shm_destroy(&shm);
        return;
    }
    rc = rtp_shm_header_check(shm.hdr, shm.size, shm.name, sizes, RTP_VOXEL_U16, &d);
    tap_ok(rc == RTP_ESHM && tu_diag_has(&d, shm.name, "ready 0", TU_END),
           "a fresh loader segment is not ready: %s", d.msg);
    tap_ok(shm.hdr->creator_pid == (uint64_t)getpid() && shm.hdr->uid == (uint32_t)getuid(),
           "the loader fills in the creator");
    shm.hdr->ready = 1;
    memset(&d, 0, sizeof d);
    rc = rtp_shm_header_check(shm.hdr, shm.size, shm.name, sizes, RTP_VOXEL_U16, &d);
    tap_ok(rc == 0, "once ready, the loader's segment passes the readers' check: %s", d.msg);
    rc = rtp_shm_header_check(shm.hdr, shm.size, shm.name, sizes, RTP_VOXEL_U8, &d);
    tap_ok(rc == RTP_ERANGE && tu_diag_has(&d, shm.name, "type u16, want u8", TU_END),
           "the loader's segment read as another type is refused: %s", d.msg);
    rtp_shm_destroy(&shm);
}

int main(void)
{
    test_layout();
    test_accepts();
    test_forged();
    test_loader_segment();
    tu_cleanup();
    return tap_done();
}
