/* ref: rtpara's reference renderer, double precision, written from
 * docs/CONVENTIONS.md alone: the plain 64-tap cubic B-spline sum (or
 * trilinear), its derivatives, curvature, rays, marching, bricks, shading.
 * Slow on purpose; for tests on small volumes and images. */
#ifndef RTP_TESTS_REF_H
#define RTP_TESTS_REF_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "proto/proto.h"

/* Served voxel values as floats, normalized as the shaders see them
 * (v / (2^bits - 1) for integer types, raw for f32). The block may be the
 * whole volume or a brick with its ghost voxels: voxel (x, y, z) of the
 * whole volume is data[((z-oz)*dims[1] + (y-oy))*dims[0] + (x-ox)]. Indices
 * are clamped to the WHOLE volume's faces first; an index that is then
 * outside the block is counted in `outside` (and clamped into the block):
 * a brick renderer that needs voxels it was not given. */
struct rtp_ref_volume {
    const float *data;
    uint32_t sizes[3];  /* the whole volume */
    uint32_t origin[3]; /* of the block in the whole volume */
    uint32_t dims[3];   /* of the block; all 0: the whole volume */
    double spacing[3];  /* world units per voxel; all 0: 1 */
    uint64_t outside;   /* out: accesses outside the block */
};

/* What rtp_ref_eval computes. */
enum {
    RTP_REF_VALUE = 1u,
    RTP_REF_GRAD = 2u,
    RTP_REF_HESS = 4u,
};

/* Field and derivatives at one point, world units. */
struct rtp_ref_sample {
    double value;
    double grad[3];
    double hess[9]; /* row-major */
};

/* The field at world position p: B-spline (RTP_FILTER_CUBIC or UNKNOWN) or
 * trilinear. */
double rtp_ref_value(struct rtp_ref_volume *vol, enum rtp_filter filter, const double p[3]);

/* The point p where the cubic field crosses iso on the segment from in
 * (f >= iso) to out (f < iso), by 60 bisection steps. */
void rtp_ref_surface_point(struct rtp_ref_volume *vol, double iso, const double in[3],
                           const double out[3], double p[3]);

/* Value, gradient and Hessian (what = RTP_REF_* bits) of the B-spline field
 * at world position p, from the B-spline kernel and its first and second
 * derivatives; derivatives in world units (chain rule through spacing). */
void rtp_ref_eval(struct rtp_ref_volume *vol, const double p[3], unsigned what,
                  struct rtp_ref_sample *out);

/* CONVENTIONS.md curvature: n = -g/|g|, G = -PHP/|g|, k1 >= k2. n may be
 * NULL. H is row-major (sample.hess). With |g| = 0: n = 0, k1 = k2 = 0. */
void rtp_ref_curvature(const double g[3], const double H[9], double n[3], double *k1, double *k2);

struct rtp_ref_camera {
    double eye[3], center[3], up[3];
    double fov_deg; /* vertical */
};

/* One render. Zero values mean defaults where stated. */
struct rtp_ref_desc {
    struct rtp_ref_camera cam;
    uint32_t width, height;
    double iso; /* normalized served units, as the shaders */
    /* Several surfaces (docs/CONVENTIONS.md, "Several surfaces"): nsurf 0
     * is one opaque surface at iso in the Phong base 0.9 0.8 0.7; else
     * surf[0..nsurf) (iso normalized like iso), those of opacity > 0
     * shown, every crossing of any of them its own hit, blended by
     * rtp_ref_layers (unless one surface at opacity 1 is all there is). */
    uint32_t nsurf;
    struct rtp_ref_surf {
        double iso;
        double rgb[3];
        double opacity;
    } surf[RTP_SURF_MAX];
    uint32_t nth;           /* 1..RTP_HITS_MAX; 0: 1 */
    double step;            /* voxels; 0: 0.5 */
    enum rtp_shade shade;   /* UNKNOWN: phong */
    enum rtp_filter filter; /* UNKNOWN: cubic */
    uint32_t region_origin[3];
    uint32_t region_size[3]; /* all 0: the whole volume */
    /* Object space: render only the hits this brick owns (box in voxels of
     * the whole volume, inside the region), its first nth, nearest first. */
    bool brick;
    uint32_t brick_origin[3];
    uint32_t brick_size[3];
};

struct rtp_ref_hit {
    double t;      /* depth: distance eye -> hit along the ray, world */
    double p[3];   /* hit position, world */
    double n[3];   /* outward normal -g/|g| (not flipped) */
    double k1, k2; /* 1/world units */
    double rgb[3]; /* shaded colour in [0, 1] */
    bool cap;      /* hit at the region entry by the cap rule */
    uint32_t k;    /* index of the sample that owns the crossing */
    uint8_t surf;  /* index into desc.surf (0 with nsurf 0) */
};

/* Whole image: hit[0..nhits) are the first nth crossings (the shown one is
 * hit[nth-1] when nhits == nth). Brick: the brick's first nth owned hits.
 * Several surfaces: the first RTP_HITS_MAX crossings (of the brick), or
 * fewer where those from the nth on reach opacity RTP_BLEND_OPAQUE. */
struct rtp_ref_pixel {
    uint32_t nhits;
    struct rtp_ref_hit hit[RTP_HITS_MAX];
};

/* Ray direction (unit) of pixel (px, py), CONVENTIONS.md. */
void rtp_ref_ray(const struct rtp_ref_desc *d, double px, double py, double dir[3]);

/* Renders width*height pixels into out (row 0 at the top). Returns 0, or
 * RTP_EINVAL (diag says which field) for a bad desc, or RTP_ERANGE when a
 * brick needed voxels outside the block it was given (vol->outside). */
int rtp_ref_render(const struct rtp_ref_desc *d, struct rtp_ref_volume *vol,
                   struct rtp_ref_pixel *out, struct rtp_diag *diag);

/* Object-space merge: every pixel's hits of all nbricks images, sorted by
 * depth, the first nth kept. out may not alias the inputs. */
void rtp_ref_merge(const struct rtp_ref_pixel *const *bricks, size_t nbricks, size_t npixels,
                   uint32_t nth, struct rtp_ref_pixel *out);

/* Framelet layout of a rendering: nlayers layers of w*h, layer-major.
 * Whole image (nlayers 1): the nth hit; brick: hit l in layer l. bgr gets
 * round(255 c) in BGR order, depth t (+inf: none, colour 0), curv (k1, k2)
 * pairs when not NULL (0 for no hit). Several surfaces, whole image: the
 * front-to-back blend of the hits from the nth on, each colour rounded to
 * u8 first (docs/CONVENTIONS.md), with the depth and curvature of the
 * first blended. */
void rtp_ref_layers(const struct rtp_ref_desc *d, const struct rtp_ref_pixel *px, uint32_t nlayers,
                    uint8_t *bgr, float *depth, float *curv);
/* The same, and for a brick of several surfaces the surf plane (nlayers *
 * w * h; RTP_SURF_NONE: no hit) when surf is not NULL. */
void rtp_ref_layers_surf(const struct rtp_ref_desc *d, const struct rtp_ref_pixel *px,
                         uint32_t nlayers, uint8_t *bgr, float *depth, float *curv, uint8_t *surf);
/* Whether d shows several surfaces (or a translucent one): its hits are
 * blended, RTP_HITS_MAX per pixel. */
bool rtp_ref_multi(const struct rtp_ref_desc *d);

/* Served voxels (x fastest, little-endian in memory) to the floats the
 * shaders see: u8/u16 v / (2^bits - 1) (UNORM textures), i8/i16
 * v / (2^(bits-1) - 1) (SNORM, clamped at -1), f32 as is. Returns 0 or
 * RTP_EINVAL for an unknown type. */
int rtp_ref_normalize(const void *vox, enum rtp_voxel type, size_t n, float *out);

/* The divisor rtp_ref_normalize uses for type: 255, 65535, 127, 32767, or
 * 1 for f32 (0 for an unknown type). */
double rtp_ref_norm_divisor(enum rtp_voxel type);

/* A desc from a FRAME_REQ and VOLUME_INFO: camera, size, iso normalized
 * ((iso - offset)/scale / rtp_ref_norm_divisor(served_type): what a
 * UNORM/SNORM texture of that type gives the shader; served_bits is not
 * used, the loader serves full-width types), nth,
 * step, shade, filter, region; for decomp object the brick of `rank` from
 * the assignment table. Returns 0 or RTP_EINVAL (rank not assigned). */
int rtp_ref_desc_from_frame_req(struct rtp_ref_desc *out, const struct rtp_frame_req *fr,
                                const struct rtp_volume_info *vi, uint32_t rank,
                                struct rtp_diag *diag);

#endif
