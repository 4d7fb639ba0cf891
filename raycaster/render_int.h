/* raycaster/render_int: the renderer's private state (struct rtp_rc) and the
 * seams between its rooms: program.c (shader variants), upload.c (the brick
 * texture and its skip grid), proxy.c (the proxy geometry pass) and render.c
 * (the frame), which uses the other three; none of them uses render.c. */
#ifndef RTP_RAYCASTER_RENDER_INT_H
#define RTP_RAYCASTER_RENDER_INT_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "proto/proto.h"
#include "raycaster/gl.h"
#include "raycaster/raycaster.h"
#include "raycaster/skip.h"

#define MAX_LAYERS RTP_HITS_MAX

// clang-format off
#define UNIFORMS(X) \
    X(u_eye) X(u_f) X(u_ra) X(u_ua) X(u_img) X(u_tile) \
    X(u_rlo) X(u_rhi) X(u_blo) X(u_bhi) X(u_olo) X(u_ohi) \
    X(u_isp) X(u_sp) X(u_dlo) X(u_step) X(u_iso) X(u_first) \
    X(u_nlayers) X(u_shade) X(u_grid) X(u_gdim) X(u_igdim) X(u_block) X(u_iblock) \
    X(u_D) X(u_near) X(u_far) X(u_vol) X(u_voln) X(u_inv_dsize) X(u_lip) \
    X(u_proxy) X(u_quads) X(u_proj) X(u_eps) X(u_peye) \
    X(u_rgb) X(u_isos) X(u_alpha) X(u_sidx) X(u_nsurf) X(u_nth) \
    X(u_occ) X(u_occ_margin) X(u_vrlo) X(u_vrhi)
// clang-format on

/* shader variants: bits of the index */
enum {
    V_CUBIC = 1,
    V_SKIP = 2,
    V_HESS = 4,
    V_COUNT = 8,
    V_PROXY = 16,
    V_WHOLE = 32,
    V_ONE = 64,    /* one layer: measured 3-7 % less CPU for Phong than 8 */
    V_MULTI = 128, /* several surfaces or translucency (8 tagged layers) */
    V_OCC = 256,   /* object space: the occluder pass's far limit */
    V_NUM = 512
};

struct prog {
    GLuint id;
    struct {
#define U_MEMBER(n) GLint n;
        UNIFORMS(U_MEMBER)
#undef U_MEMBER
    } u;
};

/* A target of ray distances (proxy.c, occ.c): an R32F colour texture the
 * ray pass samples and a depth buffer that keeps each pixel's nearest face;
 * it keeps the largest size asked for. Zero: no GL objects yet. */
struct rtp_rc_dtarget {
    GLuint tex, depth, fbo;
    uint32_t w, h;
};

struct rtp_rc {
    struct rtp_ctx *ctx;
    struct rtp_gl gl;
    struct rtp_rc_desc desc; /* defaults resolved */
    struct prog prog[V_NUM];
    GLuint vao, vol_tex, grid_tex, lip_tex, fbo;
    GLuint vol_nearest; /* sampler object: the brick without filtering (unit 5) */
    GLuint rb[MAX_LAYERS];
    uint32_t fb_w, fb_h, fb_layers;
    /* brick */
    bool have_brick;
    enum rtp_voxel type;
    const char *fmt;
    float norm; /* voxel -> texture units */
    uint32_t dlo[3], dsize[3], ilo[3], isize[3], vsizes[3];
    uint32_t tex_size[3];
    GLenum tex_ifmt;
    float spacing[3];
    double scale, offset;
    struct rtp_skip skip;
    bool grid_uploaded;
    float *conv; /* I8/I16 -> F32 and repacking; per upload, grows */
    size_t conv_cap;
    double ms_upload, ms_grid;
    /* proxy geometry: exposed faces of non-below blocks per isovalue */
    bool no_proxy;
    struct prog proxy;
    GLuint quad_tex;
    struct rtp_rc_dtarget px; /* the proxy pass's target */
    uint32_t *quads;          /* (block << 3) | face; grows per isovalue */
    size_t quads_cap, nquads;
    uint32_t *qrow; /* first face of each (y, z) row of blocks; +1 entry */
    size_t qrow_cap;
    uint32_t *cull; /* runs of the faces the pass draws, per frame */
    size_t cull_cap;
    GLuint cull_tex;     /* RG32UI, like quad_tex: those runs */
    size_t nfaces_drawn; /* runs drawn by the last proxy pass */
    size_t *run_col;     /* rtp_rc_runs scratch: 2 x blocks in x */
    size_t run_col_cap;
    bool fbo_depth;    /* px.depth attached to fbo (early rejection) */
    GLuint face_ibo;   /* indices of the faces' two triangles (proxy.vert) */
    size_t face_ibo_n; /* faces it holds */
    /* occlusion (occ.c): the loader's coarse min grid of the whole volume */
    bool no_occ;      /* rtp_rc_set_occ(false), RTP_RC_NO_OCC */
    bool occ_have;    /* a grid is set */
    bool occ_count;   /* count the culled rays (a read-back; tests, verbose) */
    uint64_t occ_gen; /* the generation it came with */
    uint32_t occ_block, occ_dims[3], occ_sizes[3];
    float *occ_min; /* served units, per block */
    size_t occ_min_cap;
    float occ_absmax;   /* served units */
    uint8_t *occ_above; /* per block: wholly above the frame's isovalue */
    size_t occ_above_cap;
    uint32_t *occ_quads; /* runs of the occluder faces (rtp_rc_runs) */
    size_t occ_quads_cap, occ_nquads;
    uint32_t *occ_vis; /* those not in the owned box's shadow this frame */
    size_t occ_vis_cap;
    bool occ_keep_shadowed; /* tests: draw the shadowed runs too */
    bool occ_key_valid;     /* occ_quads are for this key */
    float occ_key_iso;
    uint32_t occ_key_box[12]; /* region and owned box, voxels */
    int occ_key_side[3];      /* the eye's side of the owned box per axis */
    struct prog occ_prog;
    GLuint occ_quad_tex;
    struct rtp_rc_dtarget occt; /* the occluder pass's target */
    struct prog rej_prog;       /* reject.frag: culled pixels to depth 1 */
    bool occ_warm;              /* occluder and reject passes drawn once */
    GLuint rej_fbo;             /* px.depth alone, for the reject pass */
    float *occ_rb;              /* the target read back (occ_count) */
    size_t occ_rb_cap;
    /* frame */
    struct rtp_msg req_msg; /* the FRAME_REQ as a message, for rtp_msg_validate */
    /* outputs */
    uint32_t *rbuf; /* RGBA32UI readback, one layer */
    size_t rbuf_cap;
    uint8_t *bgr;
    float *depth, *curv;
    uint8_t *surf;     /* several surfaces: the surface of each hit */
    size_t out_pixels; /* capacity in pixels*layers */
};

/* Milliseconds since t0 (rtp_now_us). */
static inline double rtp_rc_ms_since(uint64_t t0)
{
    return (double)(rtp_now_us() - t0) / 1000.0;
}

/* ---- program.c --------------------------------------------------------- */

/* Compiles and links the stage pair vert + frag (embedded shader names) for
 * the variant's #defines into *pg and looks up its uniforms. Returns 0 or
 * RTP_EGL with diag naming the shader and its log. */
int rtp_rc_prog_build(struct rtp_rc *rc, const char *vert, const char *frag, unsigned variant,
                      struct prog *pg, struct rtp_diag *diag);
/* The ray-casting program of a variant (V_* bits), built on first use and
 * kept in rc. NULL with diag set when it does not build. */
const struct prog *rtp_rc_prog_get(struct rtp_rc *rc, unsigned variant, struct rtp_diag *diag);
/* Deletes every program of rc (the context must be current). */
void rtp_rc_prog_free(struct rtp_rc *rc);

/* ---- upload.c ---------------------------------------------------------- */

/* The brick on unit 0 (filtered: the march) and on unit 5 (the nearest
 * sampler object: single texels), leaving unit 0 active. */
void rtp_rc_bind_brick(struct rtp_rc *rc);

/* ---- proxy.c ----------------------------------------------------------- */

/* Classifies the skip grid for the n isovalues iso_tex[] (texture units,
 * ascending, n <= RTP_SURF_MAX; see rtp_skip_classify_n), builds the proxy
 * faces and uploads both, unless they are already for these; *ms gets the
 * time it took (0 when cached). Returns 0, RTP_ENOMEM or RTP_EGL. */
int rtp_rc_grid_upload(struct rtp_rc *rc, const float *iso_tex, uint32_t n, double *ms,
                       struct rtp_diag *diag);

/* The camera of a frame as the proxy pass needs it: eye, unit forward f,
 * and the half-extents of the image plane at distance 1 along the right
 * (ra) and up (ua) axes. */
struct rtp_rc_view {
    double eye[3], f[3], ra[3], ua[3];
};

/* The proxy pass for the tile x, y, w, h of req's image: per pixel, the
 * distance along its ray to the nearest exposed face of a non-below block,
 * into rc->px.tex and rc->px.depth. *used is false (and nothing drawn)
 * when proxies are off, there are no faces, or the eye is inside the grid.
 * Returns 0 or RTP_EGL. */
int rtp_rc_proxy_draw(struct rtp_rc *rc, const struct rtp_rc_view *v,
                      const struct rtp_frame_req *req, uint32_t x, uint32_t y, uint32_t w,
                      uint32_t h, bool *used, struct rtp_diag *diag);

/* Grows t to at least w x h, making its GL objects on first use (the
 * texture is bound on texture unit `unit` meanwhile); what names the target
 * in the error. Returns 0 or RTP_EGL. */
int rtp_rc_dtarget_grow(struct rtp_rc *rc, struct rtp_rc_dtarget *t, unsigned unit, uint32_t w,
                        uint32_t h, const char *what, struct rtp_diag *diag);
/* Deletes t's GL objects (the context current) and zeroes it. */
void rtp_rc_dtarget_free(struct rtp_rc *rc, struct rtp_rc_dtarget *t);

/* Faces travel as runs, pairs ((first block << 3) | face, blocks in the
 * run), in an RG32UI texture this wide (proxy.vert reads run q at (q &
 * 4095, q >> 12)); a buffer of runs is padded to whole rows of it. */
#define RTP_RC_QUAD_W 4096u

/* Uploads n runs to tex (texture unit 4 meanwhile; nothing for n 0). */
void rtp_rc_quads_upload(struct rtp_rc *rc, GLuint tex, const uint32_t *runs, size_t n);
/* Bytes for n runs in whole rows of the quad texture (what
 * rtp_rc_quads_upload reads). */
size_t rtp_rc_runs_bytes(size_t n);

/* Exposed faces of a block grid merged into runs as they are visited in
 * block order (z, then y, then x): a y or z face extends the run of the
 * same face that ends at the block before it in x, an x face the run of
 * the same face and column that ends at the row before it in y (same z).
 * A run is one quad, so the faces' triangles drop from 2 a face to 2 a
 * run (for the head's 4 slabs at 512^2, 21.3k proxy faces -> 8.2k runs):
 * llvmpipe pays ~0.4 us a quad for its vertex stage and setup. The union
 * of a run's widened (or inset) faces and the run's widened (inset) quad
 * cover the same pixels but the seams between an inset run's blocks, which
 * lie inside the run's union of blocks (occ.c's inset argument holds). */
struct rtp_rc_runs {
    uint32_t **buf; /* the runs, grown in whole rows of RTP_RC_QUAD_W */
    size_t *cap;    /* bytes */
    size_t n;       /* runs so far */
    size_t gx, sz;  /* blocks in x, in an xy slice */
    size_t last[6]; /* per y or z face: the run to extend + 1, 0: none */
    size_t *col;    /* per x face and column: the run to extend + 1 */
};
/* Starts runs into *buf (*cap bytes) for a grid of dims blocks; returns 0
 * or RTP_ENOMEM. */
int rtp_rc_runs_begin(struct rtp_rc *rc, struct rtp_rc_runs *m, uint32_t **buf, size_t *cap,
                      const uint32_t dims[3]);
/* Adds face f (0..5: -x +x -y +y -z +z) of block i at x, y, z; returns 0,
 * RTP_EINVAL (f > 5) or RTP_ENOMEM (the runs so far stay). */
int rtp_rc_runs_add(struct rtp_rc_runs *m, size_t i, size_t x, size_t y, size_t z, uint32_t f);

/* One pass of proxy.vert + proxy.frag (the proxy's and the occluder's):
 * f->nfaces runs of exposed faces of a block grid, clipped and widened as f says,
 * into the distance target t over w x h (cleared to FLT_MAX first), with
 * the world -> clip matrix m and the eye; f->what names the pass in the
 * error. Returns 0 or RTP_EGL. */
struct rtp_rc_faces {
    const struct prog *prog;
    GLuint quads;           /* RG32UI texture of runs (rtp_rc_quads_upload) */
    size_t nfaces;          /* runs */
    const uint32_t *gdim;   /* blocks per axis */
    float block, eps;       /* block edge, widening (voxels; < 0: inset) */
    float dlo[3];           /* grid origin (voxels) */
    float vrlo[3], vrhi[3]; /* clip box (voxels; +-1e30: none) */
    GLenum front;           /* winding of a face seen from outside */
    const char *what;
};
int rtp_rc_faces_draw(struct rtp_rc *rc, struct rtp_rc_dtarget *t, const struct rtp_rc_faces *f,
                      const struct rtp_frame_req *req, const double eye[3], uint32_t w, uint32_t h,
                      const GLfloat m[16], struct rtp_diag *diag);

/* ---- occ.c --------------------------------------------------------------- */

/* The frame's occluder pass (object space, one opaque surface, first hit):
 * the blocks of the coarse grid wholly above iso_tex (texture units) inside
 * the region region[6] (origin, size; voxels), their faces that may lie in
 * front of the owned box obox[6], rasterized inset into rc->occt.tex over
 * the tile x, y, w, h: per pixel the nearest such face's distance (FLT_MAX:
 * none). *used is false (nothing drawn) without a grid, with culling off,
 * or without a face; *margin gets the world distance the shader adds;
 * *nfaces the faces drawn. Returns 0, RTP_ENOMEM or RTP_EGL. */
int rtp_rc_occ_draw(struct rtp_rc *rc, const struct rtp_rc_view *v, const struct rtp_frame_req *req,
                    float iso_tex, const uint32_t region[6], const uint32_t obox[6], uint32_t x,
                    uint32_t y, uint32_t w, uint32_t h, bool *used, float *margin, size_t *nfaces,
                    struct rtp_diag *diag);
/* The occluder pass's program and its target (sized for req's whole
 * image), made on first use; RTP_EGL with diag when either fails. */
int rtp_rc_occ_ready(struct rtp_rc *rc, const struct rtp_frame_req *req, struct rtp_diag *diag);
/* Frees occ.c's buffers and GL objects (the context current). */
void rtp_rc_occ_free(struct rtp_rc *rc);

/* proxy.c's world -> clip matrix (m, column-major; row: its rows) of the
 * tile x, y, w, h, for the squared distances d2 (eye to the geometry's
 * box, > 0), far2 (to its farthest corner) and the squared image-plane
 * axes ra2, ua2. */
void rtp_rc_projection(const struct rtp_rc_view *v, const struct rtp_frame_req *req, uint32_t x,
                       uint32_t y, uint32_t w, uint32_t h, double d2, double far2, double ra2,
                       double ua2, GLfloat m[16], double row[4][4]);

#endif
