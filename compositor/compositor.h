/* compositor: merges the framelets of one frame into a FRAME — tile placement
 * (screen space) or per-pixel nearest depth with an n-th hit merge (object
 * space). The merge core (composite.c) is pure; run.c puts it on sockets. */
#ifndef RTP_COMPOSITOR_H
#define RTP_COMPOSITOR_H

#include <stdbool.h>
#include <stdint.h>

#include "proto/proto.h"

/* ---- the process ------------------------------------------------------- */

#define RTP_COMPOSITOR_MSG_MB_DEFAULT 256 /* largest framelet, MiB, when 0 is given */
#define RTP_COMPOSITOR_MSG_MB_MAX 4096

/* Zero value: defaults (endpoints are required). */
struct rtp_compositor_desc {
    const char *framereq_ep; /* SUB connect: FRAME_REQ from the viewer */
    const char *bind_ep;     /* PULL bind: FRAMELETs from the raycasters */
    const char *frame_ep;    /* PUSH connect: FRAME to the viewer */
    const char *ctl_ep;      /* PUSH connect: HELLO/HEARTBEAT/BYE */
    uint32_t max_msg_mb;     /* largest framelet accepted, ..._MSG_MB_MAX at most;
                                0: RTP_COMPOSITOR_MSG_MB_DEFAULT */
    int verbose;             /* 1: one line per frame on stderr */
};

/* Runs until SIGINT/SIGTERM (rtp_net_stop). desc and its four endpoints
 * must be given, max_msg_mb in range (asserted: caller mistakes); zero
 * fields take their defaults. Returns 0 or a negative RTP_E* code with diag
 * naming the endpoint and the reason. */
int rtp_compositor_run(const struct rtp_compositor_desc *desc, struct rtp_diag *diag);

/* ---- the merge core ---------------------------------------------------- */

/* Frames being collected at once. A FRAME_REQ that finds every slot busy
 * forces the oldest frame out, degraded. */
#define RTP_COMP_SLOTS 3

/* rtp_comp_add_framelet results that are not errors. */
#define RTP_COMP_ACCEPTED 0
#define RTP_COMP_LATE 1    /* frame already sent: dropped by frame id */
#define RTP_COMP_UNKNOWN 2 /* no FRAME_REQ seen for this frame id yet */

/* One entry of a pixel's hit list with several surfaces: 8 bytes, so a
 * pixel's RTP_HITS_MAX entries fill one 64-byte cache line (three arrays,
 * depth, colour and surface apart, made the merge of 4 bricks at 1024^2
 * 3 cache lines a pixel). */
struct rtp_comp_hit {
    float depth;
    uint8_t bgr[3];
    uint8_t surf; /* index into the FRAME_REQ's surf[] */
};

struct rtp_comp_slot {
    bool used;
    struct rtp_frame_req req;
    uint64_t t_start_us; /* deadline clock: first framelet or head of queue */
    bool clock_started;
    uint64_t t_first_us; /* first framelet in */
    uint32_t nreceived;
    bool got[RTP_ASSIGN_MAX];                  /* by assignment index */
    struct rtp_rank_time cost[RTP_ASSIGN_MAX]; /* as the framelets reported it */
    float composite_ms;
    /* Output planes, width*height, and for object space with nth > 1 or
     * several surfaces the per-pixel hit lists (list_n entries per pixel,
     * nearest first; several surfaces: RTP_HITS_MAX with the surface of
     * each, blended when the frame goes out). */
    bool multi;      /* rtp_surf_set.multi of req */
    uint32_t list_n; /* entries per pixel of the lists; 0: no lists */
    uint8_t *bgr;
    float *depth;
    float *curv;
    float *ldepth;
    uint8_t *lbgr;
    float *lcurv;
    uint8_t *lsurf;
    struct rtp_comp_hit *lhit;  /* several surfaces: list_n entries a pixel */
    uint8_t *lcount;            /* several surfaces: entries used per pixel */
    size_t cap_lcount;          /* pixels lcount and lhit hold */
    size_t cap_px;              /* pixels the planes hold */
    size_t cap_list;            /* list entries the lists hold */
    size_t cap_curv, cap_lcurv; /* the same for curvature (curvature-raw only) */
};

/* Called for every frame that goes out, oldest id first. f and its planes
 * are valid during the call only. A non-zero return is passed back. */
typedef int (*rtp_comp_emit_fn)(void *user, const struct rtp_frame *f);

struct rtp_comp {
    struct rtp_comp_slot slot[RTP_COMP_SLOTS];
    uint64_t last_sent_id;
    bool sent_any;
    rtp_comp_emit_fn emit;
    void *user;
    struct rtp_frame out;
    /* counters for the log */
    uint64_t n_frames, n_degraded, n_late, n_bad;
};

/* Sets up an empty compositor that emits through emit(user, frame). */
void rtp_comp_init(struct rtp_comp *c, rtp_comp_emit_fn emit, void *user);
/* Frees every buffer; c may be reused after rtp_comp_init. */
void rtp_comp_fini(struct rtp_comp *c);

/* Registers the FRAME_REQ of a new frame (older or repeated ids are
 * ignored). Buffers grow here when the image grows, never per frame.
 * Returns 0, RTP_ENOMEM, or the emit callback's result. */
int rtp_comp_add_req(struct rtp_comp *c, const struct rtp_frame_req *req, uint64_t now_us,
                     struct rtp_diag *diag);

/* Merges one framelet. Returns RTP_COMP_ACCEPTED, RTP_COMP_LATE,
 * RTP_COMP_UNKNOWN, or a negative code when the framelet contradicts its
 * FRAME_REQ (diag names the rank, the field and the value). A frame that
 * becomes complete is emitted, after any older frame still waiting (those go
 * out degraded: a newer complete frame supersedes them). */
int rtp_comp_add_framelet(struct rtp_comp *c, const struct rtp_framelet *fl, uint64_t now_us,
                          struct rtp_diag *diag);

/* Emits the oldest frame, degraded, when its deadline has passed (and so on
 * for the next). Returns 0 or the emit callback's result. */
int rtp_comp_tick(struct rtp_comp *c, uint64_t now_us);

/* Microseconds until the oldest frame's deadline (0 when passed), or -1
 * when no frame is waiting. */
int64_t rtp_comp_wait_us(const struct rtp_comp *c, uint64_t now_us);

/* Moves every waiting frame's deadline clock on by us: time the process
 * did not run (a SIGSTOP) is no framelet's fault. */
void rtp_comp_shift(struct rtp_comp *c, uint64_t us);

/* Emits every waiting frame, degraded (used on shutdown). */
int rtp_comp_flush(struct rtp_comp *c);

#endif
