/* tests/loader/test_serve: rtp-loader as a process over real ZeroMQ —
 * HELLO/HEARTBEAT/BYE on ctl, VOLUME_INFO, BRICK over shm (segment mapped
 * read-only, ghosts clamped at faces) and inline, ERROR for bad requests,
 * and no /dev/shm segment left after SIGTERM, SIGINT, or SIGKILL + reap. */
#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "loader/loader.h"
#include "proto/net.h"
#include "tests/loader/util.h"
#include "tests/tap.h"

#define SX 40
#define SY 30
#define SZ 20

static pid_t child = -1;
static void *zctx, *req, *ctl;
static zmq_msg_t zm;
static struct rtp_buf buf;
static char ep[600], ctlep[600];

static uint16_t vval(uint32_t x, uint32_t y, uint32_t z)
{
    return (uint16_t)((x * 3 + y * 5 + z * 7) % 4096);
}

/* The blocks of og (8 voxels, the SX x SY x SZ volume of vval) whose
 * value is not the min (max: the max) of vval over the block widened by 2
 * voxels below and 1 above, clamped to the volume. */
static int grid_wrong(const struct rtp_occ_grid *og, bool max)
{
    int wrong = 0;
    for (uint32_t i = 0; i < og->dims[0] * og->dims[1] * og->dims[2]; i++) {
        uint32_t bb[3] = {i % og->dims[0], i / og->dims[0] % og->dims[1],
                          i / (og->dims[0] * og->dims[1])};
        uint32_t n[3] = {SX, SY, SZ}, lo[3], hi[3];
        for (int k = 0; k < 3; k++) {
            lo[k] = bb[k] * 8 >= 2 ? bb[k] * 8 - 2 : 0;
            hi[k] = (bb[k] + 1) * 8 + 1 < n[k] - 1 ? (bb[k] + 1) * 8 + 1 : n[k] - 1;
        }
        uint32_t m = max ? 0 : 1u << 30;
        for (uint32_t z = lo[2]; z <= hi[2]; z++)
            for (uint32_t y = lo[1]; y <= hi[1]; y++)
                for (uint32_t x = lo[0]; x <= hi[0]; x++) {
                    uint32_t v = vval(x, y, z);
                    m = max ? (v > m ? v : m) : (v < m ? v : m);
                }
        float f;
        memcpy(&f, og->values + 4 * i, 4);
        wrong += f != (float)m;
    }
    return wrong;
}

static pid_t spawn(const char *const *argv, const char *errpath)
{
    pid_t p = fork();
    if (p == 0) {
        if (errpath) {
            int fd = open(errpath, O_WRONLY | O_CREAT | O_TRUNC, 0600);
            if (fd >= 0)
                dup2(fd, 2);
        }
        execv(argv[0], (char *const *)argv);
        _exit(127);
    }
    return p;
}

/* Waits for pid up to ms; returns its exit status or -1 on timeout. */
static int wait_for(pid_t p, int ms)
{
    for (int i = 0; i < ms / 10; i++) {
        int st;
        pid_t r = waitpid(p, &st, WNOHANG);
        if (r == p)
            return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
        usleep(10000);
    }
    return -1;
}

static bool shm_exists(const char *name)
{
    char path[160];
    snprintf(path, sizeof path, "/dev/shm%s", name);
    return access(path, F_OK) == 0;
}

/* Receives on ctl until a message of type t arrives (heartbeats counted). */
static bool ctl_wait(enum rtp_msg_type t, int ms, int *beats)
{
    struct rtp_msg m;
    struct rtp_diag d;
    uint64_t end = rtp_now_us() + (uint64_t)ms * 1000;
    while (rtp_now_us() < end) {
        if (rtp_net_recv(ctl, &zm, &m, 100, &d) != 0)
            continue;
        if (m.type == RTP_MSG_HEARTBEAT && beats)
            (*beats)++;
        if (m.type == t && (t != RTP_MSG_HELLO || m.u.hello.role == RTP_ROLE_LOADER))
            return true;
    }
    return false;
}

static int ask(const struct rtp_msg *q, struct rtp_msg *a)
{
    struct rtp_diag d;
    int rc = rtp_net_send(req, q, &buf, 0, &d);
    if (rc)
        return rc;
    return rtp_net_recv(req, &zm, a, 5000, &d);
}

static void test_requests(const char *shm_name)
{
    static struct rtp_msg q, a;
    q.type = RTP_MSG_VOLUME_INFO_REQ;
    q.u.volume_info_req.req_id = 11;
    int rc = ask(&q, &a);
    const struct rtp_volume_info *vi = &a.u.volume_info;
    tap_ok(rc == 0 && a.type == RTP_MSG_VOLUME_INFO && vi->req_id == 11 && vi->sizes[0] == SX &&
               vi->sizes[1] == SY && vi->sizes[2] == SZ && vi->expected[0] == 32 &&
               vi->expected[1] == SY && vi->expected[2] == SZ && vi->served_type == RTP_VOXEL_U16 &&
               vi->orig_type == RTP_VOXEL_U16 && vi->served_bits == 16 && vi->scale == 1 &&
               vi->offset == 0 && strcmp(vi->format, "seed-raw") == 0,
           "VOLUME_INFO: sizes, expected -s 32x100x20 clamped, u16 served");
    uint64_t hs = 0;
    for (uint32_t i = 0; rc == 0 && i < vi->nbins; i++)
        hs += (uint32_t)vi->hist[4 * i] | (uint32_t)vi->hist[4 * i + 1] << 8 |
              (uint32_t)vi->hist[4 * i + 2] << 16 | (uint32_t)vi->hist[4 * i + 3] << 24;
    tap_ok(rc == 0 && vi->nbins == 256 && hs == SX * SY * SZ && vi->range[0] == 0 &&
               vi->range[1] == vval(SX - 1, SY - 1, SZ - 1),
           "VOLUME_INFO: 256-bin histogram of every voxel, range");

    memset(&q, 0, sizeof q);
    q.type = RTP_MSG_BRICK_REQ;
    struct rtp_brick_req *r = &q.u.brick_req;
    r->req_id = 12;
    r->origin[0] = 30;
    r->origin[1] = 0;
    r->origin[2] = 5;
    r->size[0] = 20;
    r->size[1] = 10;
    r->size[2] = 4;
    r->ghost = 3;
    r->xfer = RTP_XFER_SHM;
    rc = ask(&q, &a);
    const struct rtp_brick *b = &a.u.brick;
    bool box = rc == 0 && a.type == RTP_MSG_BRICK && b->origin[0] == 27 && b->size[0] == 13 &&
               b->origin[1] == 0 && b->size[1] == 13 && b->origin[2] == 2 && b->size[2] == 10 &&
               b->inner_size[0] == 10 && b->inner_origin[2] == 5;
    tap_ok(box && strcmp(b->shm_name, shm_name) == 0,
           "BRICK shm: box with ghost 3 clamped at the x and y faces");
    int fd = shm_open(b->shm_name, O_RDONLY, 0);
    struct stat st;
    memset(&st, 0, sizeof st);
    bool fs = fd >= 0 && fstat(fd, &st) == 0 && st.st_uid == getuid() &&
              (st.st_mode & 0777) == 0600 && (uint64_t)st.st_size == b->shm_size;
    tap_ok(fs, "segment: owner is us, mode 0600, size = shm_size");
    const uint8_t *map =
        fs ? mmap(NULL, (size_t)b->shm_size, PROT_READ, MAP_SHARED, fd, 0) : MAP_FAILED;
    if (fd >= 0)
        close(fd);
    if (map != MAP_FAILED) {
        const struct rtp_shm_header *h = (const void *)map;
        tap_ok(memcmp(h->magic, RTP_SHM_MAGIC, 8) == 0 && h->ready == 1 &&
                   h->creator_pid == (uint64_t)child && h->sizes[0] == SX &&
                   h->type == RTP_VOXEL_U16 && h->header_size == RTP_SHM_HEADER_SIZE,
               "segment header: magic, ready, creator pid, sizes, type");
        int bad = 0;
        for (uint32_t z = 0; box && z < b->size[2]; z++)
            for (uint32_t y = 0; y < b->size[1]; y++)
                for (uint32_t x = 0; x < b->size[0]; x++) {
                    uint16_t v;
                    memcpy(&v, map + b->offset + x * 2 + y * b->stride_y + z * b->stride_z, 2);
                    if (v != vval(b->origin[0] + x, b->origin[1] + y, b->origin[2] + z))
                        bad++;
                }
        tap_ok(box && bad == 0, "BRICK shm: every voxel of the mapped box (ghosts too)");
        munmap((void *)map, (size_t)b->shm_size);
    } else {
        tap_ok(false, "segment maps read-only");
    }
    r->xfer = RTP_XFER_INLINE;
    r->req_id = 13;
    rc = ask(&q, &a);
    int bad = 0;
    box = rc == 0 && a.type == RTP_MSG_BRICK && b->size[0] == 13 && b->nbytes == 2u * 13 * 13 * 10;
    for (uint32_t z = 0; box && z < b->size[2]; z++)
        for (uint32_t y = 0; y < b->size[1]; y++)
            for (uint32_t x = 0; x < b->size[0]; x++) {
                uint16_t v;
                memcpy(&v, b->voxels + 2 * (x + 13 * (y + 13 * z)), 2);
                if (v != vval(27 + x, y, 2 + z))
                    bad++;
            }
    tap_ok(box && bad == 0 && b->req_id == 13, "BRICK inline: voxels");

    r->origin[2] = SZ;
    rc = ask(&q, &a);
    tap_ok(rc == 0 && a.type == RTP_MSG_ERROR && a.u.error.code == RTP_ERANGE &&
               strstr(a.u.error.text, "origin z 20"),
           "BRICK_REQ origin outside: ERROR naming field and value");
    /* the occlusion grid: blocks of 8 (40x30x20 is small), each the min
     * over the block widened by 2 voxels below and 1 above, clamped */
    memset(&q, 0, sizeof q);
    q.type = RTP_MSG_OCC_REQ;
    q.u.occ_req.req_id = 14;
    rc = ask(&q, &a);
    const struct rtp_occ_grid *og = &a.u.occ_grid;
    bool shape = rc == 0 && a.type == RTP_MSG_OCC_GRID && og->req_id == 14 && og->block == 8 &&
                 og->dims[0] == 5 && og->dims[1] == 4 && og->dims[2] == 3 &&
                 og->absmax == (float)vval(SX - 1, SY - 1, SZ - 1);
    int wrong = shape ? grid_wrong(og, false) : -1;
    tap_ok(shape && wrong == 0,
           "OCC_GRID: 5x4x3 blocks of 8, each the min over its widened box "
           "(%d wrong), absmax",
           wrong);
    /* OCC_MAX_REQ: the same blocks, each the max over its widened box */
    q.type = RTP_MSG_OCC_MAX_REQ;
    q.u.occ_req.req_id = 15;
    rc = ask(&q, &a);
    shape = rc == 0 && a.type == RTP_MSG_OCC_GRID && og->req_id == 15 && og->block == 8 &&
            og->dims[0] == 5 && og->dims[1] == 4 && og->dims[2] == 3;
    wrong = shape ? grid_wrong(og, true) : -1;
    tap_ok(shape && wrong == 0,
           "OCC_MAX_REQ: an OCC_GRID of 5x4x3 blocks of 8, each the max over its widened box "
           "(%d wrong)",
           wrong);
    struct rtp_diag d;
    rtp_net_send_bytes(req, (const uint8_t *)"garbage bytes!!!", 16, 0, &d);
    rc = rtp_net_recv(req, &zm, &a, 5000, &d);
    tap_ok(rc == 0 && a.type == RTP_MSG_ERROR && a.u.error.code < 0 &&
               strstr(a.u.error.text, "malformed"),
           "malformed bytes: ERROR (%s)", rc == 0 ? a.u.error.text : d.msg);
    memset(&q, 0, sizeof q);
    q.type = RTP_MSG_HEARTBEAT;
    q.u.heartbeat.role = RTP_ROLE_TOOL;
    rc = ask(&q, &a);
    tap_ok(rc == 0 && a.type == RTP_MSG_ERROR && a.u.error.code == RTP_ETYPE,
           "unexpected message type: ERROR");
    memset(&q, 0, sizeof q);
    q.type = RTP_MSG_VOLUME_INFO_REQ;
    rc = ask(&q, &a);
    tap_ok(rc == 0 && a.type == RTP_MSG_VOLUME_INFO, "still serving after bad requests");
}

/* Starts a loader on file with session; waits until its segment exists. */
static pid_t start(const char *bin, const char *file, const char *session, bool with_ctl,
                   const char *errpath)
{
    char shm[128];
    snprintf(shm, sizeof shm, "/rtpara-%u-%s", (unsigned)getuid(), session);
    const char *argv[16] = {bin,     "--bind", ep,          "--session", session, "-q",
                            "false", "-s",     "32x100x20", file,        NULL};
    if (with_ctl) {
        argv[10] = "--ctl";
        argv[11] = ctlep;
        argv[12] = NULL;
    }
    pid_t p = spawn(argv, errpath);
    for (int i = 0; i < 500 && !shm_exists(shm); i++)
        usleep(10000);
    usleep(100000);
    return p;
}

int main(void)
{
    const char *rbin = getenv("RTP_BIN");
    char bin[512];
    snprintf(bin, sizeof bin, "%s/rtp-loader", rbin ? rbin : "bin");
    static uint16_t vox[SX * SY * SZ];
    for (uint32_t z = 0; z < SZ; z++)
        for (uint32_t y = 0; y < SY; y++)
            for (uint32_t x = 0; x < SX; x++)
                vox[x + SX * (y + SY * z)] = vval(x, y, z);
    const char *file = tu_path("serve.raw");
    tu_write_seed(file, SX, SY, SZ, 16, vox);
    snprintf(ep, sizeof ep, "ipc://%s", tu_path("rep.ipc"));
    snprintf(ctlep, sizeof ctlep, "ipc://%s", tu_path("ctl.ipc"));
    char session[64], shm[128];
    snprintf(session, sizeof session, "ts%d", (int)getpid());
    snprintf(shm, sizeof shm, "/rtpara-%u-%s", (unsigned)getuid(), session);
    struct rtp_diag d;
    zmq_msg_init(&zm);
    zctx = zmq_ctx_new();
    ctl = rtp_net_socket(zctx, ZMQ_PULL, ctlep, true, NULL, &d);
    tap_ok(ctl != NULL, "ctl PULL bound");

    /* 1: serve, then SIGTERM */
    child = start(bin, file, session, true, NULL);
    int beats = 0;
    tap_ok(ctl_wait(RTP_MSG_HELLO, 10000, NULL), "HELLO (role loader) on ctl");
    req = rtp_net_socket(zctx, ZMQ_REQ, ep, false, NULL, &d);
    test_requests(shm);
    tap_ok(ctl_wait(RTP_MSG_HEARTBEAT, 2000, &beats) && beats >= 1, "HEARTBEAT on ctl");
    kill(child, SIGTERM);
    int rc = wait_for(child, 5000);
    tap_ok(rc == 0, "SIGTERM: exits 0 within 5 s (status %d)", rc);
    tap_ok(ctl_wait(RTP_MSG_BYE, 2000, NULL), "BYE on ctl");
    tap_ok(!shm_exists(shm), "SIGTERM: %s unlinked", shm);
    rtp_net_close(&req);

    /* 2: SIGINT */
    child = start(bin, file, session, false, NULL);
    tap_ok(shm_exists(shm), "segment exists while serving");
    kill(child, SIGINT);
    rc = wait_for(child, 5000);
    tap_ok(rc == 0 && !shm_exists(shm), "SIGINT: exits 0, segment unlinked");

    /* 3: SIGKILL leaves the segment; the next loader reaps it */
    child = start(bin, file, session, false, NULL);
    kill(child, SIGKILL);
    wait_for(child, 5000);
    tap_ok(shm_exists(shm), "SIGKILL: segment survives");
    char other[80];
    snprintf(other, sizeof other, "%s-b", session);
    const char *errp = tu_path("reap.err");
    const char *argv[] = {bin, "--load-only", "--session", other, file, NULL};
    child = spawn(argv, errp);
    rc = wait_for(child, 10000);
    size_t len = 0;
    uint8_t *err = tu_read(errp, &len);
    char want[160];
    snprintf(want, sizeof want, "reaped stale segment %s", shm);
    tap_ok(rc == 0 && err && memmem(err, len, want, strlen(want)) != NULL,
           "next loader reports: %s", want);
    tap_ok(!shm_exists(shm), "stale segment gone after the reap");
    free(err);
    /* a live loader's segment is not reaped, and its name is refused */
    child = start(bin, file, session, false, NULL);
    const char *argv2[] = {bin, "--load-only", "--session", session, file, NULL};
    pid_t p2 = spawn(argv2, errp);
    rc = wait_for(p2, 10000);
    err = tu_read(errp, &len);
    tap_ok(rc == 1 && shm_exists(shm) && err && memmem(err, len, "live pid", 8) != NULL,
           "a second loader on a live session is refused, segment kept");
    free(err);
    kill(child, SIGTERM);
    wait_for(child, 5000);
    tap_ok(!shm_exists(shm), "clean up: segment unlinked");
    child = -1;

    /* a file that fails to load: exit 1 and an ERROR on ctl naming it */
    const char *bad = tu_path("short.raw");
    tu_write_seed(bad, SX, SY, 1, 16, vox);
    uint8_t hdr[7] = {SX, 0, SY, 0, SZ, 0, 16};
    FILE *bf = fopen(bad, "r+b");
    if (bf) {
        fwrite(hdr, 1, sizeof hdr, bf);
        fclose(bf);
    }
    const char *argv3[] = {bin, "--bind", ep, "--ctl", ctlep, "--session", session, bad, NULL};
    child = spawn(argv3, tu_path("bad.err"));
    rc = wait_for(child, 10000);
    struct rtp_msg m;
    bool got = false;
    for (int i = 0; i < 20 && !got; i++)
        got = rtp_net_recv(ctl, &zm, &m, 100, &d) == 0 && m.type == RTP_MSG_ERROR &&
              m.u.error.role == RTP_ROLE_LOADER && strstr(m.u.error.text, "short.raw") &&
              strstr(m.u.error.text, "truncated");
    tap_ok(rc == 1 && got && !shm_exists(shm),
           "truncated file: exit 1, ERROR on ctl naming it, no segment");
    child = -1;

    zmq_msg_close(&zm);
    rtp_net_close(&req);
    rtp_net_close(&ctl);
    zmq_ctx_term(zctx);
    rtp_buf_free(&buf);
    tu_cleanup();
    return tap_done();
}
