/* proto: the messages every rtpara stage shares, their wire encoding and
 * validation. Encode and decode are pure functions on bytes; nothing here
 * touches a socket. docs/PROTOCOL.md describes the same bytes for outsiders. */
#ifndef RTP_PROTO_H
#define RTP_PROTO_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

/* ---- errors ------------------------------------------------------------ */

enum {
    RTP_OK = 0,
#define RTP_ERR(name, text) RTP_##name##_INDEX,
#include "proto/errors.def"
#undef RTP_ERR
};
enum rtp_err {
    RTP_EOK = 0,
#define RTP_ERR(name, text) RTP_##name = -RTP_##name##_INDEX,
#include "proto/errors.def"
#undef RTP_ERR
};

/* Text for a code returned by any rtp_ function (0 or negative). */
const char *rtp_strerror(int code);

/* A diagnostic for the user: names the field and the value. */
struct rtp_diag {
    char msg[256];
};

/* printf into diag (NULL-safe); returns code so callers can `return`. An
 * argument may be diag->msg itself, to wrap the message with context. */
int rtp_diag_set(struct rtp_diag *diag, int code, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

/* ---- enums ------------------------------------------------------------- */
/* Each enum is one X-macro list, X(NAME, "name"), from which the enum (an
 * UNKNOWN = 0 before the list, a COUNT after it) and its name table in
 * proto.c are both generated. The position in the list is the value on the
 * wire (docs/PROTOCOL.md): append, never reorder. */

#define RTP_MSG_TYPE_LIST(X)                                                                       \
    X(HELLO, "HELLO")                     /* 1 */                                                  \
    X(BYE, "BYE")                         /* 2 */                                                  \
    X(HEARTBEAT, "HEARTBEAT")             /* 3 */                                                  \
    X(VOLUME_INFO_REQ, "VOLUME_INFO_REQ") /* 4 */                                                  \
    X(VOLUME_INFO, "VOLUME_INFO")         /* 5 */                                                  \
    X(BRICK_REQ, "BRICK_REQ")             /* 6 */                                                  \
    X(BRICK, "BRICK")                     /* 7 */                                                  \
    X(FRAME_REQ, "FRAME_REQ")             /* 8 */                                                  \
    X(FRAMELET, "FRAMELET")               /* 9 */                                                  \
    X(FRAME, "FRAME")                     /* 10 */                                                 \
    X(ERROR, "ERROR")                     /* 11 */                                                 \
    X(OCC_REQ, "OCC_REQ")                 /* 12 */                                                 \
    X(OCC_GRID, "OCC_GRID")               /* 13 */                                                 \
    X(OCC_MAX_REQ, "OCC_MAX_REQ")         /* 14 */

#define RTP_ROLE_LIST(X)                                                                           \
    X(LOADER, "loader")         /* 1 */                                                            \
    X(RAYCASTER, "raycaster")   /* 2 */                                                            \
    X(COMPOSITOR, "compositor") /* 3 */                                                            \
    X(VIEWER, "viewer")         /* 4 */                                                            \
    X(TOOL, "tool")             /* 5 */

/* X(NAME, "name", bytes per voxel) */
#define RTP_VOXEL_LIST(X)                                                                          \
    X(U8, "u8", 1)   /* 1 */                                                                       \
    X(I8, "i8", 1)   /* 2 */                                                                       \
    X(U16, "u16", 2) /* 3 */                                                                       \
    X(I16, "i16", 2) /* 4 */                                                                       \
    X(F32, "f32", 4) /* 5 */

#define RTP_XFER_LIST(X)                                                                           \
    X(SHM, "shm")       /* 1: descriptor into the loader's shared-memory segment */                \
    X(INLINE, "inline") /* 2: voxels inside the message */

#define RTP_SHADE_LIST(X)                                                                          \
    X(PHONG, "phong")            /* 1 */                                                           \
    X(NORMALS, "normals")        /* 2 */                                                           \
    X(DEPTH, "depth")            /* 3 */                                                           \
    X(CURV_MEAN, "curv-mean")    /* 4 */                                                           \
    X(CURV_GAUSS, "curv-gauss")  /* 5 */                                                           \
    X(CURV_2D, "curv-2d")        /* 6 */                                                           \
    X(CURV_RAW, "curvature-raw") /* 7: like CURV_2D, and the framelet carries k1, k2 */

#define RTP_FILTER_LIST(X)                                                                         \
    X(CUBIC, "cubic")         /* 1: B-spline through 8 trilinear fetches */                        \
    X(TRILINEAR, "trilinear") /* 2: plain hardware trilinear */

#define RTP_DECOMP_LIST(X)                                                                         \
    X(SCREEN, "screen") /* 1: tiles of the image */                                                \
    X(OBJECT, "object") /* 2: bricks of the volume */

#define RTP_MSG_MEMBER_(name, text) RTP_MSG_##name,
#define RTP_ROLE_MEMBER_(name, text) RTP_ROLE_##name,
#define RTP_VOXEL_MEMBER_(name, text, bytes) RTP_VOXEL_##name,
#define RTP_XFER_MEMBER_(name, text) RTP_XFER_##name,
#define RTP_SHADE_MEMBER_(name, text) RTP_SHADE_##name,
#define RTP_FILTER_MEMBER_(name, text) RTP_FILTER_##name,
#define RTP_DECOMP_MEMBER_(name, text) RTP_DECOMP_##name,

enum rtp_msg_type { RTP_MSG_UNKNOWN = 0, RTP_MSG_TYPE_LIST(RTP_MSG_MEMBER_) RTP_MSG_COUNT };
enum rtp_role { RTP_ROLE_UNKNOWN = 0, RTP_ROLE_LIST(RTP_ROLE_MEMBER_) RTP_ROLE_COUNT };
enum rtp_voxel { RTP_VOXEL_UNKNOWN = 0, RTP_VOXEL_LIST(RTP_VOXEL_MEMBER_) RTP_VOXEL_COUNT };
enum rtp_xfer { RTP_XFER_UNKNOWN = 0, RTP_XFER_LIST(RTP_XFER_MEMBER_) RTP_XFER_COUNT };
enum rtp_shade { RTP_SHADE_UNKNOWN = 0, RTP_SHADE_LIST(RTP_SHADE_MEMBER_) RTP_SHADE_COUNT };
enum rtp_filter { RTP_FILTER_UNKNOWN = 0, RTP_FILTER_LIST(RTP_FILTER_MEMBER_) RTP_FILTER_COUNT };
enum rtp_decomp { RTP_DECOMP_UNKNOWN = 0, RTP_DECOMP_LIST(RTP_DECOMP_MEMBER_) RTP_DECOMP_COUNT };

#undef RTP_MSG_MEMBER_
#undef RTP_ROLE_MEMBER_
#undef RTP_VOXEL_MEMBER_
#undef RTP_XFER_MEMBER_
#undef RTP_SHADE_MEMBER_
#undef RTP_FILTER_MEMBER_
#undef RTP_DECOMP_MEMBER_

/* Names for the enums above ("phong", "screen", "u16", ...); NULL if out of
 * range (0 is "unknown"). rtp_*_parse returns the UNKNOWN value for an
 * unknown name. */
const char *rtp_msg_type_name(int t);
const char *rtp_role_name(int r);
const char *rtp_voxel_name(int v);
const char *rtp_xfer_name(int x);
const char *rtp_shade_name(int s);
const char *rtp_filter_name(int f);
const char *rtp_decomp_name(int d);
enum rtp_voxel rtp_voxel_parse(const char *s);
enum rtp_shade rtp_shade_parse(const char *s);
enum rtp_filter rtp_filter_parse(const char *s);
enum rtp_decomp rtp_decomp_parse(const char *s);
enum rtp_role rtp_role_parse(const char *s);
/* Bytes per voxel of a type, 0 for an unknown one. */
size_t rtp_voxel_size(enum rtp_voxel v);

/* ---- limits (checked by the decoder) ----------------------------------- */

#define RTP_MAGIC 0x31505452u /* bytes "RTP1" */
#define RTP_VERSION 3         /* docs/PROTOCOL.md, Versions: 3 added the surfaces */
#define RTP_HEADER_SIZE 16
#define RTP_STR_MAX 255         /* a string field, bytes, no NUL inside */
#define RTP_ERROR_TEXT_MAX 1023 /* ERROR text */
#define RTP_VOLUME_DIM_MAX 16384
#define RTP_IMAGE_DIM_MAX 8192
#define RTP_ASSIGN_MAX 256
#define RTP_HITS_MAX 8
#define RTP_SURF_MAX 4     /* surfaces per FRAME_REQ */
#define RTP_SURF_NONE 255u /* FRAMELET surf plane: no hit */
#define RTP_HIST_BINS_MAX 4096
#define RTP_MSG_SIZE_MAX ((size_t)1 << 30)    /* whole message, bytes */
#define RTP_OCC_BLOCK_MAX 1024                /* OCC_GRID block, voxels */
#define RTP_OCC_CELLS_MAX ((uint32_t)1 << 22) /* OCC_GRID blocks in all */
#define RTP_SHM_NAME_MAX 63

/* ---- messages ---------------------------------------------------------- */
/* Strings are NUL-terminated in the structs, u16 length + bytes on the wire.
 * Bulk arrays point into the decoded buffer (no copy; not aligned: use
 * memcpy) or, for encoding, into the caller's memory. */

struct rtp_hello { /* HELLO (ready), BYE */
    uint8_t role;  /* enum rtp_role */
    uint32_t rank; /* raycaster rank; 0 for singletons */
    uint32_t pid;
    char host[RTP_STR_MAX + 1];
    char text[RTP_STR_MAX + 1]; /* free text: program name, BYE reason */
};

struct rtp_heartbeat {
    uint8_t role;
    uint32_t rank;
    uint64_t seq;
    uint64_t time_us; /* sender's CLOCK_MONOTONIC */
};

struct rtp_volume_info_req {
    uint32_t req_id;
};

struct rtp_volume_info {
    uint32_t req_id;
    char source[RTP_STR_MAX + 1]; /* the file it came from */
    char format[32];              /* "seed-raw", "raw", "nrrd", "nifti1", ... */
    uint32_t sizes[3];            /* whole volume, voxels */
    uint32_t expected[3];         /* displayed region size (-s, clamped) */
    uint8_t orig_type;            /* enum rtp_voxel, as in the file */
    uint8_t orig_bits;
    uint8_t served_type; /* enum rtp_voxel, as served (U8 when quantized) */
    uint8_t served_bits;
    float spacing[3]; /* world units per voxel, > 0 */
    double range[2];  /* data min, max in the file's units */
    double scale;     /* data value = offset + scale * served value */
    double offset;
    uint32_t nbins; /* histogram of served values over [vmin, vmax] */
    double hist_lo; /* served-value range the bins cover */
    double hist_hi;
    const uint8_t *hist; /* nbins little-endian u32 counts */
};

struct rtp_brick_req {
    uint32_t req_id;
    uint32_t origin[3]; /* the inner box, voxels of the whole volume */
    uint32_t size[3];
    uint32_t ghost; /* extra voxels on every side, clamped at faces */
    uint8_t xfer;   /* enum rtp_xfer wanted */
};

struct rtp_brick {
    uint32_t req_id;
    uint8_t xfer;       /* enum rtp_xfer */
    uint8_t type;       /* enum rtp_voxel of the voxels */
    uint32_t origin[3]; /* delivered box, ghosts included, clamped */
    uint32_t size[3];
    uint32_t inner_origin[3]; /* requested box, clamped to the volume */
    uint32_t inner_size[3];
    uint64_t generation; /* changes when the loader reloads */
    /* RTP_XFER_SHM: voxel (x,y,z) of the delivered box is at
     * offset + x*voxel_size + y*stride_y + z*stride_z in the segment. */
    char shm_name[RTP_SHM_NAME_MAX + 1];
    uint64_t shm_size;
    uint64_t offset;
    uint64_t stride_y;
    uint64_t stride_z;
    /* RTP_XFER_INLINE: size[0]*size[1]*size[2] voxels, x fastest. */
    uint64_t nbytes;
    const uint8_t *voxels;
};

struct rtp_occ_req { /* OCC_REQ and OCC_MAX_REQ */
    uint32_t req_id;
};

/* OCC_GRID: the loader's coarse min grid (the answer to OCC_REQ) or max
 * grid (to OCC_MAX_REQ) of the whole served volume (docs/PROTOCOL.md):
 * block (bx, by, bz) covers voxels [b B, (b+1) B) per axis and holds the
 * min (the max) over that box widened by the cubic filter's support (2
 * voxels below, 1 above, clamped to the volume), in served voxel units, so
 * every filtered sample in the closed block is >= it (<= it). */
struct rtp_occ_grid {
    uint32_t req_id;
    uint64_t generation; /* the BRICK generation it was made from */
    uint32_t sizes[3];   /* the whole volume, voxels */
    uint32_t block;      /* B, 1..RTP_OCC_BLOCK_MAX */
    uint32_t dims[3];    /* ceil(sizes / B) per axis */
    float absmax;        /* largest |voxel| of the volume, served units */
    /* dims[0]*dims[1]*dims[2] little-endian f32, x fastest */
    const uint8_t *values;
};

struct rtp_assign {
    uint32_t rank;
    /* screen: x, y, w, h of the tile (pixels, y down from the top);
     * object: origin x, y, z and size x, y, z of the brick (voxels). */
    uint32_t box[6];
};

#define RTP_FRAME_NO_SKIP 0x01u /* disable empty-space skipping */
#define RTP_FRAME_LOWRES 0x02u  /* a preview while the user drags */
#define RTP_FRAME_KEEP 0x04u    /* render even when newer ones wait (PROTOCOL.md) */
#define RTP_FRAME_AGAIN 0x08u   /* re-published after a compositor restart: render again */

/* One isosurface of a frame. */
struct rtp_surface {
    float iso;     /* data units, finite */
    float rgb[3];  /* base colour, each in [0, 1] */
    float opacity; /* [0, 1] */
};

/* Default colour of surface i when none is given; [0] is the Phong base
 * colour of a single surface (0.9 0.8 0.7). */
extern const float rtp_surf_palette[RTP_SURF_MAX][3];
/* Default opacity of surface i when none is given: 1 for surface 0, 0.3
 * for the others. */
float rtp_surf_default_opacity(uint32_t i);

struct rtp_frame_req;
/* Sets req to one opaque surface at iso (data units) in
 * rtp_surf_palette[0]: the frame of protocol version 2. */
void rtp_frame_req_one_surface(struct rtp_frame_req *req, float iso);

/* The surfaces a frame shows (docs/CONVENTIONS.md, "Several surfaces"):
 * those of opacity > 0, by isovalue ascending (ties: by index). multi is
 * false for exactly one shown surface at opacity 1, the frame of version 2
 * (one crossing per pixel, no blending). */
struct rtp_surf_set {
    uint32_t n;
    uint8_t index[RTP_SURF_MAX]; /* into req->surf */
    bool multi;
};
void rtp_frame_req_surfaces(const struct rtp_frame_req *req, struct rtp_surf_set *out);

/* Front-to-back blend of one pixel's crossings (docs/CONVENTIONS.md): n
 * crossings nearest first, crossing i with colour bgr[i * bstride ..+3]
 * (u8 B, G, R) of surface surf[i * sstride] (an index into req->surf).
 * The first nth - 1 are stripped; colour += (1 - A) a c, A += (1 - A) a,
 * until A >= RTP_BLEND_OPAQUE or the crossings run out. out gets the
 * blend over black, rounded to u8. Returns the index of the first crossing
 * blended (the one whose depth and curvature the pixel shows), or -1. The
 * raycaster (screen space) and the compositor (bricks) both call it, so
 * one raycaster and N bricks round alike. */
#define RTP_BLEND_OPAQUE 0.995f
int rtp_surf_blend(const struct rtp_frame_req *req, const uint8_t *bgr, size_t bstride,
                   const uint8_t *surf, size_t sstride, uint32_t n, uint8_t out[3]);

struct rtp_frame_req {
    uint64_t frame_id;
    float eye[3], center[3], up[3];
    float fov_deg;                         /* vertical, (0, 180) */
    uint32_t width, height;                /* whole image */
    uint32_t nsurf;                        /* 1..RTP_SURF_MAX */
    struct rtp_surface surf[RTP_SURF_MAX]; /* [nsurf..] unused (zero) */
    uint32_t nth;                          /* 1..RTP_HITS_MAX */
    uint8_t shade;                         /* enum rtp_shade */
    uint8_t filter;                        /* enum rtp_filter */
    uint8_t decomp;                        /* enum rtp_decomp */
    uint8_t flags;                         /* RTP_FRAME_* */
    float step;                            /* voxels, (0, 8] */
    uint32_t region_origin[3];             /* displayed region, voxels */
    uint32_t region_size[3];
    uint32_t deadline_ms; /* compositor waits at most this long */
    uint32_t nassign;
    struct rtp_assign assign[RTP_ASSIGN_MAX];
};

struct rtp_framelet {
    uint64_t frame_id;
    uint32_t rank;
    uint8_t decomp;  /* enum rtp_decomp */
    uint8_t nlayers; /* hits per pixel carried, 1..RTP_HITS_MAX */
    uint8_t has_curv;
    uint32_t width, height; /* whole image */
    uint32_t x, y, w, h;    /* the rectangle carried (whole image for bricks) */
    float render_ms;        /* wall time of the work on this frame */
    float cpu_ms;           /* process CPU time of the same work (and encoding) */
    uint32_t pixels;        /* rays marched: entered the owned box; <= w*h */
    uint8_t has_surf;       /* 1: the surf plane is carried (several surfaces) */
    /* layer-major: layer l of bgr at bgr + l*w*h*3, rows top first;
     * depth: nlayers*w*h f32 (distance eye->hit, +inf = no hit);
     * curv: nlayers*w*h*2 f32 (k1, k2) when has_curv;
     * surf: nlayers*w*h u8, the FRAME_REQ surface of each hit (its index
     * in surf[]; RTP_SURF_NONE = no hit), when has_surf. */
    const uint8_t *bgr;
    const uint8_t *depth;
    const uint8_t *curv;
    const uint8_t *surf;
};

/* A rank's costs for one frame, as its FRAMELET reported them. */
struct rtp_rank_time {
    uint32_t rank;
    float render_ms;
    float cpu_ms;
    uint32_t pixels;
};

#define RTP_FRAME_DEGRADED 0x01u

struct rtp_frame {
    uint64_t frame_id;
    uint32_t width, height;
    uint8_t flags; /* RTP_FRAME_DEGRADED */
    uint8_t has_curv;
    float composite_ms;
    float total_ms; /* compositor: first framelet in to frame out */
    uint32_t nranks;
    struct rtp_rank_time ranks[RTP_ASSIGN_MAX];
    uint32_t nmissing;
    uint32_t missing[RTP_ASSIGN_MAX];
    const uint8_t *bgr;   /* w*h*3 */
    const uint8_t *depth; /* w*h f32 */
    const uint8_t *curv;  /* w*h*2 f32 when has_curv */
};

struct rtp_error_msg {
    int32_t code; /* an RTP_E* code */
    uint8_t role;
    uint32_t rank;
    char text[RTP_ERROR_TEXT_MAX + 1];
};

struct rtp_msg {
    enum rtp_msg_type type;
    union {
        struct rtp_hello hello; /* HELLO and BYE */
        struct rtp_heartbeat heartbeat;
        struct rtp_volume_info_req volume_info_req;
        struct rtp_volume_info volume_info;
        struct rtp_brick_req brick_req;
        struct rtp_brick brick;
        struct rtp_frame_req frame_req;
        struct rtp_framelet framelet;
        struct rtp_frame frame;
        struct rtp_error_msg error;
        struct rtp_occ_req occ_req;
        struct rtp_occ_grid occ_grid;
    } u;
};

/* ---- codec ------------------------------------------------------------- */

/* Decodes one whole message from buf[0..len). Checks magic, version, type,
 * the length field against len, every count and size against the bytes
 * given, every enum and dimension against its range, and that camera values
 * are finite. Pointers in *out point into buf. Returns 0 or a negative
 * RTP_E* code with diag saying which field had which value. */
int rtp_msg_decode(const uint8_t *buf, size_t len, struct rtp_msg *out, struct rtp_diag *diag);

/* Checks a decoded or about-to-be-encoded message for consistency (ranges,
 * finite values, tiles inside the image, ...). Used by decode and encode. */
int rtp_msg_validate(const struct rtp_msg *m, struct rtp_diag *diag);

/* Bytes rtp_msg_encode will write for m. */
size_t rtp_msg_encoded_size(const struct rtp_msg *m);

/* Encodes m into buf (capacity cap); *len gets the bytes written. Validates
 * first. Returns 0, RTP_ETRUNC when cap is too small, or RTP_EINVAL. */
int rtp_msg_encode(const struct rtp_msg *m, uint8_t *buf, size_t cap, size_t *len,
                   struct rtp_diag *diag);

/* Reads only the 16-byte header: type and payload length. */
int rtp_msg_peek(const uint8_t *buf, size_t len, enum rtp_msg_type *type, uint32_t *payload_len,
                 struct rtp_diag *diag);

/* Overwrites cpu_ms in an encoded FRAMELET (buf, len: the whole message,
 * as rtp_msg_encode wrote it): the one field a raycaster knows only after
 * encoding, since the encoding is part of the CPU it reports. Returns 0, or
 * RTP_EINVAL (not a whole FRAMELET, or cpu_ms negative or not finite). */
int rtp_framelet_patch_cpu(uint8_t *buf, size_t len, float cpu_ms, struct rtp_diag *diag);

/* Byte sizes of a framelet's / frame's bulk parts. */
size_t rtp_framelet_pixels_size(const struct rtp_framelet *f);
size_t rtp_frame_pixels_size(const struct rtp_frame *f);

/* ---- small helpers every stage uses ------------------------------------ */

/* A desc field's value, or def when it is 0: the "zero means default" of
 * every stage's desc, resolved once per desc (sokol's _sg_def). */
#define RTP_DEF(val, def) ((val) ? (val) : (def))

/* The frame ids a raycaster answered last (a ring of RTP_ANSWERED_MAX): a
 * FRAME_REQ published again for a peer that may have lost it is not
 * rendered twice unless it carries RTP_FRAME_AGAIN. Zero value: empty. */
#define RTP_ANSWERED_MAX 8
struct rtp_answered {
    uint64_t id[RTP_ANSWERED_MAX];
    uint32_t n, next;
};
void rtp_answered_add(struct rtp_answered *a, uint64_t id);
bool rtp_answered_has(const struct rtp_answered *a, uint64_t id);

/* Monotonic time in microseconds. */
uint64_t rtp_now_us(void);

/* Grows the buffer *p of *cap bytes to at least need bytes (never shrinks:
 * buffers are sized once and reused, not allocated per frame). need 0 or
 * <= *cap does nothing. Returns 0 or RTP_ENOMEM, leaving *p and *cap as
 * they were. */
int rtp_grow(void **p, size_t *cap, size_t need);

/* Maps the pages of [p, p + n) in one call (madvise MADV_POPULATE_WRITE
 * when write, else MADV_POPULATE_READ), not one fault a page as they are
 * first touched: faults are dear on a virtual machine. Best effort: where
 * the kernel lacks it, or the range is not all mapped, the pages fault in
 * as they would have. */
void rtp_prefault(const void *p, size_t n, bool write);

/* Parses "XxYxZ" (or "X,Y,Z") into three u32 > 0. Returns 0 or RTP_EINVAL. */
int rtp_parse_dims3(const char *s, uint32_t out[3]);
/* Parses "X,Y,Z" floats (finite). */
int rtp_parse_vec3(const char *s, float out[3]);
/* Parses "WxH". */
int rtp_parse_dims2(const char *s, uint32_t out[2]);
/* Parses "true|false|yes|no|1|0|on|off". */
int rtp_parse_bool(const char *s, bool *out);
/* Parses a decimal unsigned integer in lo..hi: digits only (no sign, no
 * space, no suffix). Returns 0 or RTP_EINVAL. */
int rtp_parse_u32(const char *s, uint32_t lo, uint32_t hi, uint32_t *out);
/* Parses a finite float (strtof, no suffix) in [lo, hi]; RTP_OPEN_LO and
 * RTP_OPEN_HI in open leave that end out. Returns 0 or RTP_EINVAL. */
#define RTP_OPEN_LO 1u
#define RTP_OPEN_HI 2u
int rtp_parse_f32(const char *s, float lo, float hi, unsigned open, float *out);

#endif
