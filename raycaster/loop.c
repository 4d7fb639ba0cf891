/* raycaster/loop: the rtp-raycaster process: VOLUME_INFO from the loader,
 * SUB to FRAME_REQ (queued in id order, see enqueue), BRICK_REQ when the
 * region or brick changes (shared memory, inline fallback), FRAMELET out,
 * HELLO, HEARTBEAT and BYE on ctl. */
#include <assert.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "proto/net.h"
#include "proto/shm.h"
#include "raycaster/raycaster.h"

/* FRAME_REQs waiting, at most: the compositor's window (RTP_COMP_SLOTS, 3
 * frames), so a viewer with up to 3 in flight loses none, even when all of
 * them arrive in one drain (the first frame's); a framelet further behind
 * the newest would find its frame pushed out of that window. */
#define QUEUE_MAX 3

struct loop {
    const struct rtp_raycaster_desc *desc;
    void *zctx, *loader, *sub, *push, *ctl;
    struct rtp_buf buf, ctl_buf;
    struct rtp_txpool pool; /* FRAMELET buffers libzmq sends without a copy */
    struct rtp_rc *rc;
    struct rtp_volume_info vi; /* hist pointer cleared */
    uint32_t req_id;
    struct rtp_ctl me;       /* HELLO/BYE/ERROR on ctl */
    struct rtp_pulse *pulse; /* HEARTBEATs, from a thread of their own */
    /* the brick on the GPU */
    bool have_brick;
    uint32_t b_origin[3], b_size[3], b_ghost;
    uint64_t b_generation;
    uint64_t occ_refused;                  /* the generation whose OCC_REQ was refused */
    bool no_occ;                           /* RTP_RC_NO_OCC: culling off, no OCC_REQ */
    struct rtp_frame_req queue[QUEUE_MAX]; /* waiting, oldest first */
    struct rtp_answered answered;          /* framelets sent, by frame id */
    uint32_t nqueue;
    struct rtp_frame_req pending; /* the one being served */
    zmq_msg_t zm;
    struct rtp_msg msg; /* receive scratch (large: not on the stack) */
};

/* A frame's error, not fatal: told to the driver and printed. A fatal one
 * is only told (rtp_raycaster_run's caller prints it). */
static void send_error(struct loop *l, int code, const char *text)
{
    rtp_net_ctl_send(l->ctl, &l->me, RTP_MSG_ERROR, code, text, NULL);
    fprintf(stderr, "rtp-raycaster %u: %s\n", l->desc->rank, text);
}

/* One request to the loader; the reply is decoded into *out (its pointers
 * into l->zm). A loader still loading answers ERROR RTP_EBUSY ("loading
 * FILE: PHASE NN %"): the request is sent again every LOADER_BUSY_MS (the
 * pulse thread's HEARTBEATs go on), for as long as it says so (the driver's
 * --ready-timeout bounds the start). loader_timeout_ms bounds each reply
 * only: a live loader answers at once, loading or not. */
/* 20 ms, not 200: every raycaster waits for the loader, so the poll's
 * period adds to the time to the first image (on average half of it; a
 * 512^3 u16 load lasts ~0.5 s), and a busy reply costs the loader's
 * responder thread microseconds */
#define LOADER_BUSY_MS 20
#define LOADER_BUSY_SLICE_MS 10
static int loader_call(struct loop *l, const struct rtp_msg *req, enum rtp_msg_type want,
                       struct rtp_msg *out, struct rtp_diag *diag)
{
    int timeout = l->desc->loader_timeout_ms;
    int rc;
    uint64_t t0 = rtp_now_us();
    bool told = false;
    for (;;) {
        rc = rtp_net_send(l->loader, req, &l->ctl_buf, 0, diag);
        if (rc)
            return rtp_diag_set(diag, rc, "loader %s: %s: %s", l->desc->loader,
                                rtp_msg_type_name(req->type), diag->msg);
        for (;;) {
            rc = rtp_net_recv(l->loader, &l->zm, out, timeout, diag);
            if (rc == RTP_EINTR && !rtp_net_stop)
                continue;
            break;
        }
        if (rc || out->type != RTP_MSG_ERROR || out->u.error.code != RTP_EBUSY)
            break;
        if (!told)
            fprintf(stderr, "rtp-raycaster %u: loader %s: %s; waiting\n", l->desc->rank,
                    l->desc->loader, out->u.error.text);
        told = true;
        for (int t = 0; t < LOADER_BUSY_MS / LOADER_BUSY_SLICE_MS && !rtp_net_stop; t++) {
            struct timespec ts = {0, LOADER_BUSY_SLICE_MS * 1000 * 1000};
            nanosleep(&ts, NULL);
        }
        if (rtp_net_stop)
            return rtp_diag_set(diag, RTP_EINTR, "loader %s: interrupted while it loads",
                                l->desc->loader);
    }
    if (told && rc == 0 && out->type != RTP_MSG_ERROR)
        fprintf(stderr, "rtp-raycaster %u: loader %s: ready after %.1f s\n", l->desc->rank,
                l->desc->loader, (double)(rtp_now_us() - t0) / 1e6);
    if (rc == RTP_ETIMEOUT)
        return rtp_diag_set(diag, rc, "loader %s: no reply to %s within %d ms", l->desc->loader,
                            rtp_msg_type_name(req->type), timeout);
    if (rc)
        return rtp_diag_set(diag, rc, "loader %s: bad reply to %s: %s", l->desc->loader,
                            rtp_msg_type_name(req->type), diag->msg);
    if (out->type == RTP_MSG_ERROR)
        return rtp_diag_set(diag, RTP_EPEER, "loader %s: %s refused: %s", l->desc->loader,
                            rtp_msg_type_name(req->type), out->u.error.text);
    if (out->type != want)
        return rtp_diag_set(diag, RTP_ETYPE, "loader %s: reply type %s to %s, expected %s",
                            l->desc->loader, rtp_msg_type_name(out->type),
                            rtp_msg_type_name(req->type), rtp_msg_type_name(want));
    return 0;
}

static int get_volume_info(struct loop *l, struct rtp_diag *diag)
{
    struct rtp_msg req, rep;
    memset(&req, 0, sizeof req);
    req.type = RTP_MSG_VOLUME_INFO_REQ;
    req.u.volume_info_req.req_id = ++l->req_id;
    int rc = loader_call(l, &req, RTP_MSG_VOLUME_INFO, &rep, diag);
    if (rc)
        return rc;
    l->vi = rep.u.volume_info;
    l->vi.hist = NULL;
    l->vi.nbins = 0;
    if (l->vi.served_type != RTP_VOXEL_U8 && l->vi.served_type != RTP_VOXEL_U16 &&
        l->vi.served_type != RTP_VOXEL_F32 && l->vi.served_type != RTP_VOXEL_I16 &&
        l->vi.served_type != RTP_VOXEL_I8)
        return rtp_diag_set(diag, RTP_EUNSUP, "loader %s: VOLUME_INFO served_type %u unsupported",
                            l->desc->loader, l->vi.served_type);
    return 0;
}

/* The process's CPU time (every thread: Mesa's and libzmq's too), ms. */
static double cpu_now_ms(void)
{
    struct timespec ts;
    if (clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts))
        return 0.0;
    return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec / 1e6;
}

/* Uploads a BRICK's voxels (first voxel at voxels; strides 0: packed) with
 * the volume's sizes, spacing and value mapping from VOLUME_INFO. */
static int upload_brick(struct loop *l, const struct rtp_brick *b, const void *voxels,
                        size_t stride_y, size_t stride_z, struct rtp_diag *diag)
{
    struct rtp_rc_brick rb = {
        .voxels = voxels,
        .type = (enum rtp_voxel)b->type,
        .stride_y = stride_y,
        .stride_z = stride_z,
        .scale = l->vi.scale,
        .offset = l->vi.offset,
    };
    memcpy(rb.origin, b->origin, sizeof rb.origin);
    memcpy(rb.size, b->size, sizeof rb.size);
    memcpy(rb.inner_origin, b->inner_origin, sizeof rb.inner_origin);
    memcpy(rb.inner_size, b->inner_size, sizeof rb.inner_size);
    memcpy(rb.volume_sizes, l->vi.sizes, sizeof rb.volume_sizes);
    memcpy(rb.spacing, l->vi.spacing, sizeof rb.spacing);
    return rtp_rc_upload(l->rc, &rb, diag);
}

/* Maps the brick's shared-memory segment read-only after checking owner,
 * mode and size; checks its header (proto/shm.h: magic, ready, sizes
 * against VOLUME_INFO, type against the BRICK's); uploads; unmaps. */
static int upload_shm(struct loop *l, const struct rtp_brick *b, struct rtp_diag *diag)
{
    size_t vs = rtp_voxel_size((enum rtp_voxel)b->type);
    struct stat st;
    uint64_t need;
    void *map;
    int fd, rc = 0;

    if (vs == 0)
        return rtp_diag_set(diag, RTP_EUNSUP, "BRICK type %u", b->type);
    need = b->offset + (uint64_t)(b->size[2] - 1) * b->stride_z +
           (uint64_t)(b->size[1] - 1) * b->stride_y + (uint64_t)b->size[0] * vs;
    if (b->stride_y < vs * b->size[0] || b->stride_z < b->stride_y * b->size[1] ||
        need > b->shm_size)
        return rtp_diag_set(diag, RTP_ERANGE,
                            "BRICK %s: offset %llu strides %llu/%llu for "
                            "%ux%ux%u need %llu bytes, shm_size %llu",
                            b->shm_name, (unsigned long long)b->offset,
                            (unsigned long long)b->stride_y, (unsigned long long)b->stride_z,
                            b->size[0], b->size[1], b->size[2], (unsigned long long)need,
                            (unsigned long long)b->shm_size);
    fd = shm_open(b->shm_name, O_RDONLY, 0);
    if (fd < 0)
        return rtp_diag_set(diag, RTP_ESHM, "BRICK shm_name %s: %s", b->shm_name, strerror(errno));
    if (fstat(fd, &st) != 0) {
        rc = rtp_diag_set(diag, RTP_ESHM, "%s: fstat: %s", b->shm_name, strerror(errno));
        goto out_close;
    }
    if (st.st_uid != getuid() || (st.st_mode & 0777) != 0600 ||
        (uint64_t)st.st_size < b->shm_size) {
        rc = rtp_diag_set(diag, RTP_ESHM,
                          "%s: owner %u mode %03o size %lld; want owner %u "
                          "mode 600 size >= shm_size %llu",
                          b->shm_name, (unsigned)st.st_uid, (unsigned)(st.st_mode & 0777),
                          (long long)st.st_size, (unsigned)getuid(),
                          (unsigned long long)b->shm_size);
        goto out_close;
    }
    map = mmap(NULL, b->shm_size, PROT_READ, MAP_SHARED, fd, 0);
    if (map == MAP_FAILED) {
        rc = rtp_diag_set(diag, RTP_ESHM, "%s: mmap %llu bytes: %s", b->shm_name,
                          (unsigned long long)b->shm_size, strerror(errno));
        goto out_close;
    }
    rc = rtp_shm_header_check(map, b->shm_size, b->shm_name, l->vi.sizes, (enum rtp_voxel)b->type,
                              diag);
    if (rc)
        goto out_unmap;
    /* the brick's pages mapped in one call, not one fault a page as the
     * upload and the skip grid read them */
    rtp_prefault((const uint8_t *)map + b->offset, (size_t)(need - b->offset), false);
    struct rtp_diag rd = {{0}};
    rc = upload_brick(l, b, (const uint8_t *)map + b->offset, b->stride_y, b->stride_z, &rd);
    if (rc)
        rtp_diag_set(diag, rc, "%s: %s", b->shm_name, rd.msg);
out_unmap:
    munmap(map, b->shm_size);
out_close:
    close(fd);
    return rc;
}

static int fetch_brick(struct loop *l, const uint32_t origin[3], const uint32_t size[3],
                       uint32_t ghost, struct rtp_diag *diag)
{
    struct rtp_msg req, rep;
    int rc;
    for (int attempt = 0; attempt < 2; attempt++) {
        bool shm = attempt == 0 && !l->desc->no_shm;
        memset(&req, 0, sizeof req);
        req.type = RTP_MSG_BRICK_REQ;
        req.u.brick_req.req_id = ++l->req_id;
        memcpy(req.u.brick_req.origin, origin, 12);
        memcpy(req.u.brick_req.size, size, 12);
        req.u.brick_req.ghost = ghost;
        req.u.brick_req.xfer = shm ? RTP_XFER_SHM : RTP_XFER_INLINE;
        uint64_t t_req = rtp_now_us();
        rc = loader_call(l, &req, RTP_MSG_BRICK, &rep, diag);
        if (rc)
            return rc;
        uint64_t t_up = rtp_now_us();
        double c_up = cpu_now_ms();
        const struct rtp_brick *b = &rep.u.brick;
        if (b->xfer == RTP_XFER_SHM) {
            rc = upload_shm(l, b, diag);
            if (rc && shm) {
                fprintf(stderr, "rtp-raycaster %u: %s; asking for INLINE\n", l->desc->rank,
                        diag->msg);
                continue;
            }
        } else if (b->xfer == RTP_XFER_INLINE) {
            size_t vs = rtp_voxel_size((enum rtp_voxel)b->type);
            uint64_t n = (uint64_t)b->size[0] * b->size[1] * b->size[2] * vs;
            if (vs == 0 || b->nbytes != n || !b->voxels)
                return rtp_diag_set(diag, RTP_ELENGTH,
                                    "loader %s: BRICK nbytes %llu for "
                                    "%ux%ux%u voxels of type %u",
                                    l->desc->loader, (unsigned long long)b->nbytes, b->size[0],
                                    b->size[1], b->size[2], b->type);
            /* inline voxels are not aligned: copy through the renderer's
             * repacking only when needed; R8 is byte data */
            struct rtp_diag rd = {{0}};
            rc = upload_brick(l, b, b->voxels, 0, 0, &rd);
            if (rc)
                rtp_diag_set(diag, rc, "loader %s: BRICK: %s", l->desc->loader, rd.msg);
        } else {
            return rtp_diag_set(diag, RTP_ERANGE, "loader %s: BRICK xfer %u", l->desc->loader,
                                b->xfer);
        }
        if (rc)
            return rc;
        l->have_brick = true;
        /* benches (tests/bench/scaling.sh) read what each rank holds */
        if (getenv("RTP_RC_VERBOSE"))
            fprintf(stderr,
                    "rtp-raycaster %u: brick origin %u,%u,%u size %ux%ux%u ghost %u %s: "
                    "%.1f MiB texture (BRICK_REQ %.1f ms, upload and skip grid %.1f ms, %.1f ms "
                    "CPU)\n",
                    l->desc->rank, origin[0], origin[1], origin[2], b->size[0], b->size[1],
                    b->size[2], ghost, rtp_voxel_name((enum rtp_voxel)b->type),
                    (double)b->size[0] * b->size[1] * b->size[2] *
                        (double)rtp_voxel_size((enum rtp_voxel)b->type) / 1048576.0,
                    (double)(t_up - t_req) / 1e3, (double)(rtp_now_us() - t_up) / 1e3,
                    cpu_now_ms() - c_up);
        memcpy(l->b_origin, origin, 12);
        memcpy(l->b_size, size, 12);
        l->b_ghost = ghost;
        l->b_generation = b->generation;
        return 0;
    }
    return rc;
}

/* The loader's occlusion grid for the brick's generation, once per
 * generation. A loader that refuses OCC_REQ (an older one answers ERROR
 * "type is 12") leaves culling off: told once, not an error. Returns
 * nonzero only when the loader failed outright (no reply). */
static int fetch_occ(struct loop *l, struct rtp_diag *diag)
{
    struct rtp_msg req, rep;
    if (l->no_occ || rtp_rc_occ_has(l->rc, l->b_generation) || l->occ_refused == l->b_generation)
        return 0;
    memset(&req, 0, sizeof req);
    req.type = RTP_MSG_OCC_REQ;
    req.u.occ_req.req_id = ++l->req_id;
    uint64_t t0 = rtp_now_us();
    int rc = loader_call(l, &req, RTP_MSG_OCC_GRID, &rep, diag);
    if (rc == RTP_EPEER || rc == RTP_ETYPE) {
        fprintf(stderr, "rtp-raycaster %u: no occlusion culling: %s\n", l->desc->rank, diag->msg);
        l->occ_refused = l->b_generation;
        return 0;
    }
    if (rc)
        return rc;
    const struct rtp_occ_grid *g = &rep.u.occ_grid;
    struct rtp_diag d = {{0}};
    if (g->generation != l->b_generation || rtp_rc_occ_set(l->rc, g, &d)) {
        fprintf(stderr,
                "rtp-raycaster %u: no occlusion culling: OCC_GRID generation %llu for "
                "brick generation %llu%s%s\n",
                l->desc->rank, (unsigned long long)g->generation,
                (unsigned long long)l->b_generation, d.msg[0] ? ": " : "", d.msg);
        l->occ_refused = l->b_generation;
        return 0;
    }
    if (getenv("RTP_RC_VERBOSE"))
        fprintf(stderr, "rtp-raycaster %u: occlusion grid %ux%ux%u blocks of %u (%.1f ms)\n",
                l->desc->rank, g->dims[0], g->dims[1], g->dims[2], g->block,
                (double)(rtp_now_us() - t0) / 1e3);
    return 0;
}

/* rtp_net_send for a FRAMELET, with cpu_ms: the process CPU since cpu0
 * (render, read-back) and the encoding, written in last; the I/O thread's
 * write comes after it (docs/PROTOCOL.md, FRAMELET). Encoded into a buffer
 * of l->pool, which libzmq sends without a copy (or into l->buf, copied,
 * while all of the pool's are still queued). */
static int send_framelet(struct loop *l, struct rtp_msg *m, double cpu0, struct rtp_diag *diag)
{
    size_t len = 0, need = rtp_msg_encoded_size(m);
    int rc;
    /* Room for a framelet of the whole image at once: balanced tiles and
     * footprints change size every frame, and a buffer grown to each new
     * largest one faults in fresh pages on the frame (with the render
     * targets', 10-25 % more CPU on the first balanced frames). */
    const struct rtp_framelet *fl = &m->u.framelet;
    size_t px = (size_t)fl->w * fl->h, whole = (size_t)fl->width * fl->height;
    size_t room = px && whole > px ? need / px * whole + need % px + need : need;
    struct rtp_txslot *slot;
    uint8_t *data;
    if ((rc = rtp_net_encode_pooled(m, &l->pool, room, &l->buf, &data, &len, &slot, diag)))
        return rc;
    if ((rc = rtp_framelet_patch_cpu(data, len, (float)(cpu_now_ms() - cpu0), diag))) {
        if (slot)
            rtp_txslot_put(slot);
        return rc;
    }
    return rtp_net_send_encoded(l->push, data, len, slot, ZMQ_DONTWAIT, diag);
}

static const struct rtp_assign *find_assign(const struct rtp_frame_req *fr, uint32_t rank)
{
    for (uint32_t i = 0; i < fr->nassign && i < RTP_ASSIGN_MAX; i++)
        if (fr->assign[i].rank == rank)
            return &fr->assign[i];
    return NULL;
}

/* Renders fr if it assigns work to this rank. A frame the renderer refuses
 * is reported (ERROR) and skipped; a loader failure is fatal (returned, with
 * diag). */
static int serve_frame(struct loop *l, const struct rtp_frame_req *fr, struct rtp_diag *diag)
{
    const struct rtp_assign *as = find_assign(fr, l->desc->rank);
    uint32_t origin[3], size[3], ghost;
    struct rtp_rc_out out;
    struct rtp_msg m;
    char text[512];
    int rc;

    if (!as)
        return 0;
    if (fr->decomp == RTP_DECOMP_OBJECT) {
        memcpy(origin, as->box, 12);
        memcpy(size, as->box + 3, 12);
    } else {
        memcpy(origin, fr->region_origin, 12);
        memcpy(size, fr->region_size, 12);
    }
    for (int a = 0; a < 3; a++)
        if (size[a] == 0 || origin[a] + (uint64_t)size[a] > l->vi.sizes[a]) {
            snprintf(text, sizeof text, "FRAME_REQ %llu: box axis %d %u+%u outside volume %u",
                     (unsigned long long)fr->frame_id, a, origin[a], size[a], l->vi.sizes[a]);
            send_error(l, RTP_ERANGE, text);
            return 0;
        }
    ghost = (uint32_t)ceilf(fr->step) + 2;
    bool fetched = false;
    if (!l->have_brick || memcmp(origin, l->b_origin, 12) != 0 ||
        memcmp(size, l->b_size, 12) != 0 || ghost > l->b_ghost) {
        rc = fetch_brick(l, origin, size, ghost, diag);
        if (rc) {
            l->have_brick = false;
            rtp_net_ctl_send(l->ctl, &l->me, RTP_MSG_ERROR, rc, diag->msg, NULL);
            return rc; /* the loader failed: fatal */
        }
        fetched = true;
    }
    if (fr->decomp == RTP_DECOMP_OBJECT && (rc = fetch_occ(l, diag))) {
        l->have_brick = false;
        rtp_net_ctl_send(l->ctl, &l->me, RTP_MSG_ERROR, rc, diag->msg, NULL);
        return rc; /* the loader failed: fatal */
    }
    /* --test-delay-ms: the main thread is busy, the pulse thread is not */
    for (uint32_t t = 0; t < l->desc->test_delay_ms / 10 && !rtp_net_stop; t++) {
        struct timespec ts = {0, 10L * 1000L * 1000L};
        nanosleep(&ts, NULL);
    }
    double cpu0 = cpu_now_ms();
    rc = rtp_rc_render(l->rc, fr, as, &out, diag);
    if (rc) {
        snprintf(text, sizeof text, "FRAME_REQ %llu: %s", (unsigned long long)fr->frame_id,
                 diag->msg);
        send_error(l, rc, text);
        return 0;
    }
    if (out.occ && getenv("RTP_RC_OCC_COUNT"))
        fprintf(stderr,
                "rtp-raycaster %u: frame %llu: occluder pass %.2f ms, %zu faces, %u of %u rays "
                "culled\n",
                l->desc->rank, (unsigned long long)fr->frame_id, out.ms_occ, out.occ_faces,
                out.occ_culled, out.pixels);
    else if (out.occ && getenv("RTP_RC_VERBOSE"))
        fprintf(stderr, "rtp-raycaster %u: frame %llu: occluder pass %.2f ms, %zu faces\n",
                l->desc->rank, (unsigned long long)fr->frame_id, out.ms_occ, out.occ_faces);
    if (fetched && getenv("RTP_RC_VERBOSE"))
        fprintf(stderr,
                "rtp-raycaster %u: frame %llu after the brick: texture %.1f ms, skip grid %.1f "
                "ms; classify %.1f ms, render %.1f ms, readback %.1f ms\n",
                l->desc->rank, (unsigned long long)fr->frame_id, out.ms_upload, out.ms_grid,
                out.ms_skip, out.ms_render, out.ms_readback);
    memset(&m, 0, sizeof m);
    m.type = RTP_MSG_FRAMELET;
    rtp_rc_framelet(&out, fr, l->desc->rank, &m.u.framelet);
    /* The compositor's ZMQ_MAXMSGSIZE would drop a larger framelet with
     * the connection, unseen: the frame would only come out degraded. */
    size_t need = rtp_msg_encoded_size(&m), lim = (size_t)l->desc->max_msg_mb << 20;
    if (need > lim) {
        snprintf(text, sizeof text,
                 "framelet of frame %llu is %.1f MiB (%ux%u, %u layer%s%s), over the limit %u "
                 "MiB (--max-msg-mb)",
                 (unsigned long long)fr->frame_id, (double)need / (1 << 20), out.w, out.h,
                 out.nlayers, out.nlayers == 1 ? "" : "s", out.has_curv ? ", curvature" : "",
                 l->desc->max_msg_mb);
        send_error(l, RTP_ERANGE, text);
        return 0;
    }
    rc = send_framelet(l, &m, cpu0, diag);
    if (!rc)
        rtp_answered_add(&l->answered, fr->frame_id);
    if (rc && rc != RTP_ETIMEOUT && rc != RTP_EINTR)
        fprintf(stderr, "rtp-raycaster %u: framelet %llu to %s: %s\n", l->desc->rank,
                (unsigned long long)fr->frame_id, l->desc->framelet, diag->msg);
    return 0;
}

/* Queues fr behind the waiting requests. A waiting request without
 * RTP_FRAME_KEEP gives way to fr (the newest wins: rtp-viewer's drags); one
 * with it stays and renders first (rtp-snap's orbits: 2 frames in flight, none
 * skipped). fr older than the newest waiting is stale and dropped; the same id
 * replaces it; with QUEUE_MAX waiting, the oldest is dropped. */
static void enqueue(struct loop *l, const struct rtp_frame_req *fr)
{
    uint32_t k = 0;
    /* published again for a peer that lost it; ours is with the compositor
     * unless that restarted (RTP_FRAME_AGAIN) */
    if (!(fr->flags & RTP_FRAME_AGAIN) && rtp_answered_has(&l->answered, fr->frame_id))
        return;
    if (l->nqueue && fr->frame_id < l->queue[l->nqueue - 1].frame_id)
        return;
    for (uint32_t i = 0; i < l->nqueue; i++)
        if ((l->queue[i].flags & RTP_FRAME_KEEP) && l->queue[i].frame_id < fr->frame_id) {
            if (k != i)
                l->queue[k] = l->queue[i];
            k++;
        }
    if (k == QUEUE_MAX) {
        memmove(&l->queue[0], &l->queue[1], (QUEUE_MAX - 1) * sizeof l->queue[0]);
        k--;
    }
    l->queue[k++] = *fr;
    l->nqueue = k;
}

/* Moves the oldest waiting request to l->pending; false when none waits. */
static bool dequeue(struct loop *l)
{
    if (!l->nqueue)
        return false;
    l->pending = l->queue[0];
    l->nqueue--;
    memmove(&l->queue[0], &l->queue[1], l->nqueue * sizeof l->queue[0]);
    return true;
}

/* Receives everything waiting on SUB (waiting up to timeout_ms for the
 * first), queueing each FRAME_REQ (enqueue). */
static int drain_sub(struct loop *l, int timeout_ms)
{
    struct rtp_msg *m = &l->msg;
    struct rtp_diag d = {{0}};
    int rc, n = 0;
    for (;;) {
        rc = rtp_net_recv(l->sub, &l->zm, m, n == 0 ? timeout_ms : 0, &d);
        if (rc == RTP_ETIMEOUT || rc == RTP_EINTR)
            break;
        n++;
        /* until a HELLO is queued, every message on the SUB (the
         * viewer's handshake heartbeats come every 100 ms) retries it */
        if (!l->me.hello)
            rtp_net_ctl_send(l->ctl, &l->me, RTP_MSG_HELLO, 0, "rtp-raycaster", NULL);
        if (rc) {
            fprintf(stderr, "rtp-raycaster %u: %s: dropped message: %s\n", l->desc->rank,
                    l->desc->framereq, d.msg);
            continue;
        }
        if (m->type == RTP_MSG_FRAME_REQ)
            enqueue(l, &m->u.frame_req);
    }
    return 0;
}

/* The desc with every zero field that has a default resolved. */
static struct rtp_raycaster_desc desc_defaults(const struct rtp_raycaster_desc *desc)
{
    struct rtp_raycaster_desc d = *desc;
    if (d.loader_timeout_ms == 0)
        d.loader_timeout_ms = RTP_RAYCASTER_LOADER_TIMEOUT_MS;
    d.max_msg_mb = RTP_DEF(d.max_msg_mb, RTP_RAYCASTER_MSG_MB_DEFAULT);
    return d;
}

int rtp_raycaster_run(const struct rtp_raycaster_desc *desc_in, struct rtp_diag *diag)
{
    assert(desc_in && diag);
    assert(desc_in->loader && desc_in->framereq && desc_in->framelet && desc_in->ctl);
    assert(desc_in->loader_timeout_ms >= 0);
    assert(desc_in->max_msg_mb <= RTP_RAYCASTER_MSG_MB_MAX);
    const struct rtp_raycaster_desc d = desc_defaults(desc_in), *desc = &d;
    struct loop *l = calloc(1, sizeof *l);
    struct rtp_sock_opts ctl_opts = {.immediate = true};
    /* no ZMTP heartbeats on the framelet link: see compositor/run.c */
    struct rtp_sock_opts push_opts = {.heartbeat_ms = -1};
    struct rtp_rc_desc rcd;
    int rc = 0;

    if (!l)
        return rtp_diag_set(diag, RTP_ENOMEM, "out of memory");
    l->desc = desc;
    l->me.role = RTP_ROLE_RAYCASTER;
    l->me.rank = desc->rank;
    zmq_msg_init(&l->zm);
    rtp_net_install_signals();
    /* blocks up to RTP_NET_HEAP_KEEP stay in the heap (trim threshold 64
     * MiB, proto/net.c) for the next brick: a fetch frees and allocates
     * again Mesa's texture storage and the skip grid's scratch, and pages
     * fresh from the kernel are dear on a virtual machine. The head at -r 4
     * -t object, 200-frame orbit (2 runs each): a fetch's texture 19.3 ->
     * 9.1 ms, skip grid 27.4 -> 17.2 ms; peak RSS 137-145 -> 156-157 MiB.
     * What libzmq's I/O thread allocates here is the inline BRICKs. */
    rtp_net_heap_keep();
    l->zctx = zmq_ctx_new();
    if (!l->zctx) {
        rc = rtp_diag_set(diag, RTP_EZMQ, "zmq_ctx_new failed");
        goto out_free;
    }
    if (!(l->loader = rtp_net_socket(l->zctx, ZMQ_REQ, desc->loader, false, NULL, diag)) ||
        !(l->sub = rtp_net_socket(l->zctx, ZMQ_SUB, desc->framereq, false, NULL, diag)) ||
        !(l->push = rtp_net_socket(l->zctx, ZMQ_PUSH, desc->framelet, false, &push_opts, diag)) ||
        !(l->ctl = rtp_net_socket(l->zctx, ZMQ_PUSH, desc->ctl, false, &ctl_opts, diag))) {
        rc = RTP_EZMQ;
        goto out_sockets;
    }
    /* from here on the process shows it runs, however long one step lasts
     * (a 1024^3 brick's upload takes seconds; the driver's STALE_US is 1 s) */
    l->pulse = rtp_net_pulse_start(l->zctx, desc->ctl, RTP_ROLE_RAYCASTER, desc->rank, diag);
    if (!l->pulse) {
        rc = RTP_EZMQ;
        goto out_sockets;
    }
    memset(&rcd, 0, sizeof rcd);
    rcd.ctx = desc->ctx;
    l->rc = rtp_rc_create(&rcd, diag);
    if (!l->rc) {
        rc = RTP_EGL;
        goto out_sockets;
    }
    /* A/B switch of the occlusion culling (raycaster/README.md) */
    const char *no_occ = getenv("RTP_RC_NO_OCC");
    l->no_occ = no_occ && *no_occ && strcmp(no_occ, "0") != 0;
    rtp_rc_set_occ(l->rc, !l->no_occ);
    /* the culled rays' count reads the target back: not in RTP_RC_VERBOSE's
     * price, which the scaling bench measures */
    rtp_rc_set_occ_count(l->rc, getenv("RTP_RC_OCC_COUNT") != NULL);
    rc = get_volume_info(l, diag);
    if (rc) {
        rtp_net_ctl_send(l->ctl, &l->me, RTP_MSG_ERROR, rc, diag->msg, NULL);
        goto out_rc;
    }
    while (!rtp_net_stop) {
        /* idle: wake now and then (a signal also ends the wait) */
        drain_sub(l, l->nqueue ? 0 : RTP_HEARTBEAT_MS);
        if (rtp_net_stop)
            break;
        if (dequeue(l)) {
            rc = serve_frame(l, &l->pending, diag);
            if (rc)
                break;
        }
    }
    rtp_net_pulse_stop(&l->pulse); /* no HEARTBEAT after the BYE */
    rtp_net_ctl_send(l->ctl, &l->me, RTP_MSG_BYE, 0, rc ? "error" : "stopped", NULL);
out_rc:
    rtp_rc_destroy(&l->rc);
out_sockets:
    rtp_net_pulse_stop(&l->pulse); /* the error paths' (NULL-safe) */
    rtp_net_close(&l->loader);
    rtp_net_close(&l->sub);
    rtp_net_close(&l->push);
    rtp_net_close(&l->ctl);
    rtp_net_ctx_term(&l->zctx);
out_free:
    zmq_msg_close(&l->zm);
    rtp_txpool_free(&l->pool);
    rtp_buf_free(&l->buf);
    rtp_buf_free(&l->ctl_buf);
    rtp_buf_free(&l->me.buf);
    free(l);
    return rc;
}
