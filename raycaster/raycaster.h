/* raycaster: the isosurface ray caster of rtpara (seed chapter 2 as
 * corrected in docs/CONVENTIONS.md): an in-process renderer (rtp_rc_*) that
 * tests and benches drive directly, the GL context modules (OSMesa or EGL)
 * and the process loop that serves FRAME_REQs over ZeroMQ. */
#ifndef RTP_RAYCASTER_H
#define RTP_RAYCASTER_H

#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>

#include "proto/proto.h"

/* ---- GL context (ctx_osmesa.c or ctx_egl.c; one is linked) -------------- */

struct rtp_ctx;

struct rtp_ctx_desc {
    bool gpu_given; /* false: SLURM_LOCALID mod ndevices, else 0 (EGL) */
    int gpu;
    bool force_gl33; /* ask for a 3.3 core context only (tests the fallback) */
};

/* Creates a headless core-profile context (4.5, else 3.3) and makes it
 * current. NULL with diag set on failure. */
struct rtp_ctx *rtp_ctx_create(const struct rtp_ctx_desc *desc, struct rtp_diag *diag);
void rtp_ctx_destroy(struct rtp_ctx **ctx);
/* Makes ctx current on this thread (cheap when it already is). */
int rtp_ctx_make_current(struct rtp_ctx *ctx);
/* Entry point of a GL function, NULL when absent. */
void *rtp_ctx_getproc(struct rtp_ctx *ctx, const char *name);
/* GLSL version the context was created for: 450 or 330. */
int rtp_ctx_glsl_version(const struct rtp_ctx *ctx);
/* "osmesa" or "egl". */
const char *rtp_ctx_kind(void);
/* Prints the devices this context module can use (one a line), 0 or error. */
int rtp_ctx_list_devices(FILE *out, struct rtp_diag *diag);

/* ---- in-process renderer ----------------------------------------------- */

struct rtp_rc;

struct rtp_rc_desc {
    struct rtp_ctx_desc ctx;
    bool count_fetches;  /* make rtp_rc_out.fetches_per_pixel valid (slower) */
    uint32_t block;      /* skip-grid block edge in voxels; 0 means 3 */
    bool r8_textures;    /* keep u8 bricks in R8 (llvmpipe filters R8 with
                          * 8-bit weights: hits move, curvature breaks);
                          * default: widened to R16 on upload */
    const char *defines; /* extra GLSL lines after the variant's #defines
                          * (measurements of shader alternatives); NULL */
};

/* Creates the context, compiles the embedded shaders (desc: zero fields
 * mean the defaults named there). NULL with diag set. */
struct rtp_rc *rtp_rc_create(const struct rtp_rc_desc *desc, struct rtp_diag *diag);
void rtp_rc_destroy(struct rtp_rc **rc);

/* A brick as it comes from the loader. */
struct rtp_rc_brick {
    const void *voxels;                      /* the delivered box's first voxel, x fastest */
    enum rtp_voxel type;                     /* served type */
    size_t stride_y, stride_z;               /* bytes between rows / slices; 0: tightly packed */
    uint32_t origin[3], size[3];             /* delivered box (ghosts included), voxels of
                                              * the whole volume */
    uint32_t inner_origin[3], inner_size[3]; /* the owned box */
    uint32_t volume_sizes[3];                /* the whole volume */
    float spacing[3];
    double scale, offset; /* served -> data: data = offset + scale * served */
};

/* Uploads a brick (the voxels are read during the call only). Types U8 and
 * U16 go to R8/R16 UNORM textures, F32 to R32F, I8/I16 are converted to
 * R32F. Builds the min-max skip grid. Returns 0 or a negative RTP_E* code
 * with diag naming the field and value (sizes, boxes, strides, mapping). */
int rtp_rc_upload(struct rtp_rc *rc, const struct rtp_rc_brick *brick, struct rtp_diag *diag);

struct rtp_rc_out {
    uint32_t x, y, w, h; /* rectangle of the image carried */
    uint32_t nlayers;
    bool has_curv;
    /* rc's own buffers, valid until the next render: layer-major, rows top
     * first; bgr nlayers*w*h*3, depth nlayers*w*h, curv nlayers*w*h*2. */
    const uint8_t *bgr;
    const float *depth;
    const float *curv;
    /* several surfaces, object space: nlayers*w*h, the FRAME_REQ surface
     * of each hit (RTP_SURF_NONE: none); else false and NULL */
    bool has_surf;
    const uint8_t *surf;
    /* where the time went, milliseconds */
    double ms_skip;           /* per-isovalue classification + grid upload */
    double ms_render;         /* draw + glFinish */
    double ms_readback;       /* glReadPixels + unpacking */
    double fetches_per_pixel; /* with rtp_rc_desc.count_fetches, else 0 */
    double ms_upload;         /* of the last rtp_rc_upload: texture upload */
    double ms_grid;           /* of the last rtp_rc_upload: min-max grid build */
    uint32_t pixels;          /* rays of the rectangle that enter the owned box */
    bool proxy;               /* the march started at the proxy geometry */
    size_t proxy_faces;       /* runs of exposed faces of non-below blocks drawn */
    bool occ;                 /* the occluder pass ran (its time is in ms_render) */
    size_t occ_faces;         /* occluder runs drawn (merged faces) */
    double ms_occ;            /* the occluder pass, classification included */
    double ms_proxy;          /* the proxy pass (its time is in ms_render) */
    uint32_t occ_culled;      /* with rtp_rc_set_occ_count: rays culled whole */
};

/* Renders one framelet. req is checked with rtp_msg_validate. assign: this
 * rank's entry (screen: tile box[0..3], inside the image; object: brick
 * box, which must equal the uploaded inner box); NULL renders the whole
 * image with the uploaded inner box as the owned box. With an object-space
 * assign only the brick's footprint is rendered (rtp_rc_footprint of its
 * box clipped to the region; out->x, y, w, h): 0x0 when no ray of the image
 * meets the box or, with skipping, every skip block of the box lies below
 * the isovalue. Returns 0 or a negative RTP_E* code with diag saying why. */
int rtp_rc_render(struct rtp_rc *rc, const struct rtp_frame_req *req,
                  const struct rtp_assign *assign, struct rtp_rc_out *out, struct rtp_diag *diag);

/* The FRAMELET of out, rendered by rank for req: every field but cpu_ms
 * (the caller's clock), its planes pointing into out (valid as out is). */
void rtp_rc_framelet(const struct rtp_rc_out *out, const struct rtp_frame_req *req, uint32_t rank,
                     struct rtp_framelet *fl);

/* What a box covers of the image (rtp_rc_footprint). */
enum rtp_rc_foot {
    RTP_RC_FOOT_UNKNOWN = 0,
    RTP_RC_FOOT_NONE, /* no ray of the image meets it: rect 0,0 0x0 */
    RTP_RC_FOOT_SOME, /* rect is the pixels whose rays can meet it */
    RTP_RC_FOOT_ALL,  /* rect is the whole image (also when the box holds
                       * the eye or crosses the plane through it) */
    RTP_RC_FOOT_COUNT
};

/* The footprint of the world box lo..hi in req's image (req validated):
 * rect (x, y, w, h; y down from the top) holds every pixel whose ray
 * (docs/CONVENTIONS.md) can meet the box, conservatively: the projected
 * corners rounded outward plus one pixel, clipped to the image. Object
 * space renders a brick's owned box only there. Pure geometry. */
enum rtp_rc_foot rtp_rc_footprint(const struct rtp_frame_req *req, const double lo[3],
                                  const double hi[3], uint32_t rect[4]);

/* Debug: evaluates the shaders' filter at n points (voxel coordinates of
 * the whole volume) of the uploaded brick: out gets per point the value
 * (fast cubic, or trilinear), the gradient and the Hessian from the fast
 * 8-fetch derivative filters (voxel units): f gx gy gz hxx hyy hzz hxy hxz
 * hyz. n <= RTP_IMAGE_DIM_MAX. Allocates per call (a test tool). */
int rtp_rc_probe(struct rtp_rc *rc, const float *pts, uint32_t n, bool trilinear, float *out,
                 struct rtp_diag *diag);

/* Turns the fetch counter on or off (see rtp_rc_desc.count_fetches). */
void rtp_rc_set_count(struct rtp_rc *rc, bool on);
/* Proxy geometry (on by default, with skipping): the march starts at the
 * rasterized first non-below block of the skip grid; off: the whole DDA.
 * Changes no pixel (tests/raycaster/test_skip.c). */
void rtp_rc_set_proxy(struct rtp_rc *rc, bool on);

/* Occlusion culling (object space; raycaster/README.md, "Occlusion"): g is
 * the loader's OCC_GRID, copied; its sizes must be the volume's (the
 * uploaded brick's). Returns 0, RTP_ERANGE (other sizes) or RTP_ENOMEM. A
 * renderer without one renders every ray, as with culling off. */
int rtp_rc_occ_set(struct rtp_rc *rc, const struct rtp_occ_grid *g, struct rtp_diag *diag);
/* Whether a grid of this generation is set. */
bool rtp_rc_occ_has(const struct rtp_rc *rc, uint64_t generation);
/* Culling on (the default, when a grid is set) or off: changes no pixel
 * (tests/raycaster/test_occ.c). */
void rtp_rc_set_occ(struct rtp_rc *rc, bool on);
/* Count the culled rays into rtp_rc_out.occ_culled (a read-back of the
 * occluder target per frame: tests and RTP_RC_VERBOSE). */
void rtp_rc_set_occ_count(struct rtp_rc *rc, bool on);

/* Texel format of the last upload ("r16", "r16 (from u8)", "r8", "r32f"). */
const char *rtp_rc_texture_format(const struct rtp_rc *rc);

/* ---- the process (loop.c) ---------------------------------------------- */

struct rtp_raycaster_desc {
    uint32_t rank;
    const char *loader;   /* REQ endpoint */
    const char *framereq; /* SUB endpoint */
    const char *framelet; /* PUSH endpoint */
    const char *ctl;      /* PUSH endpoint */
    struct rtp_ctx_desc ctx;
    int loader_timeout_ms;  /* 0 means RTP_RAYCASTER_LOADER_TIMEOUT_MS */
    bool no_shm;            /* always ask for INLINE bricks */
    uint32_t max_msg_mb;    /* the compositor's --max-msg-mb: a larger framelet
                               is an ERROR; 0 means RTP_RAYCASTER_MSG_MB_DEFAULT */
    uint32_t test_delay_ms; /* tests only: every frame's render lasts this
                               much longer (a slow GPU, a huge image) */
};

/* default of rtp_raycaster_desc.loader_timeout_ms */
#define RTP_RAYCASTER_LOADER_TIMEOUT_MS 5000
#define RTP_RAYCASTER_MSG_MB_DEFAULT 256 /* as the compositor's default */
#define RTP_RAYCASTER_MSG_MB_MAX 4096

/* Runs the process for desc (rank and the four endpoints required; zero
 * fields otherwise mean defaults) until SIGINT/SIGTERM (returns 0) or a
 * fatal error: a negative code with diag naming the peer, field and value.
 * Errors about single frames go to the viewer as ERROR and to stderr. */
int rtp_raycaster_run(const struct rtp_raycaster_desc *desc, struct rtp_diag *diag);

#endif
