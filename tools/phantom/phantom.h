/* phantom: deterministic synthetic volumes for rtpara's tests and benches
 * (sphere, torus, nested shells, Marschner-Lobb, CT-like head), their
 * analytic truth, and converters to the integer voxel types. */
#ifndef RTP_TOOLS_PHANTOM_H
#define RTP_TOOLS_PHANTOM_H

#include <stddef.h>
#include <stdint.h>

#include "proto/proto.h"

enum rtp_phantom_kind {
    RTP_PHANTOM_UNKNOWN = 0,
    RTP_PHANTOM_SPHERE, /* f = 0.5 - 0.5 tanh((r - R)/w): 1 inside, 0 out */
    RTP_PHANTOM_TORUS,  /* same profile of the distance to the tube circle */
    RTP_PHANTOM_SHELLS, /* cos-based radial profile, n shells of period L */
    RTP_PHANTOM_ML,     /* Marschner-Lobb, alpha 0.25, fM 6, on [-1,1]^3 */
    RTP_PHANTOM_HEAD,   /* CT-like head: air, skin, skull, brain, eyes */
    RTP_PHANTOM_COUNT
};

#define RTP_PHANTOM_SHELLS_MAX 8

/* Head phantom values (CT-like units, stored as-is in u16/i16): */
#define RTP_HEAD_AIR 0.0
#define RTP_HEAD_SKIN 1100.0      /* skin and soft tissue */
#define RTP_HEAD_BONE 2400.0      /* skull */
#define RTP_HEAD_BRAIN 1040.0     /* brain, slightly below skin */
#define RTP_HEAD_CSF 1010.0       /* ventricles */
#define RTP_HEAD_EYE 1020.0       /* eyeballs, in holes of the skull */
#define RTP_HEAD_ISO_SKIN 550.0   /* half way air -> skin */
#define RTP_HEAD_ISO_SKULL 1750.0 /* half way skin -> bone */

/* What to generate. The zero value of every field means its default. */
struct rtp_phantom_desc {
    enum rtp_phantom_kind kind;
    uint32_t sizes[3]; /* voxels; 0: 64^3, head 256x256x128 */
    double spacing[3]; /* world units per voxel; 0: 1 */
    double center[3];  /* world; all 0: the box centre */
    double radius;     /* sphere R, torus R (ring), shells outer radius;
                        * world; 0: 0.3 L, 0.25 L, 0.45 L with L the
                        * smallest box extent */
    double tube;       /* torus tube radius r; 0: 0.1 L */
    double edge;       /* tanh width w (world); 0: 3 * largest spacing
                        * (head: 1.5 * smallest spacing). Steeper edges alias:
                        * at w = 2 voxels the B-spline curvature of a sphere
                        * is off by 5% along the diagonals. */
    uint32_t nshells;  /* shells; 0: 3 (at most RTP_PHANTOM_SHELLS_MAX) */
    double period;     /* shells period (world); 0: 0.4 L / nshells */
};

/* The analytic truth of a phantom, in world units. */
struct rtp_phantom_truth {
    enum rtp_phantom_kind kind;
    uint32_t sizes[3];
    double spacing[3];
    double center[3];
    double radius; /* sphere R, torus ring R, shells outer radius */
    double tube;   /* torus r */
    double edge;
    double period;
    double iso;    /* the isovalue (in phantom units) of the surfaces below;
                    * head: RTP_HEAD_ISO_SKIN */
    double lo, hi; /* natural value range: [0,1], head [0, 4095] */
    /* shells: the iso surfaces' radii, outermost first. up[k] is where f
     * rises inward (a sphere enclosing higher values, k = +1/r); down[k]
     * where f rises outward (k = -1/r). */
    uint32_t nshells;
    double up[RTP_PHANTOM_SHELLS_MAX];
    double down[RTP_PHANTOM_SHELLS_MAX];
};

/* Fills in defaults and the truth. Returns 0, or RTP_EINVAL with diag
 * naming the field and value (unknown kind, zero/huge sizes, bad spacing,
 * too many shells, a torus whose tube is not inside the ring, ...). */
int rtp_phantom_truth(const struct rtp_phantom_desc *desc, struct rtp_phantom_truth *truth,
                      struct rtp_diag *diag);

/* The continuous phantom function at world position p (the voxels are its
 * samples at voxel centres). */
double rtp_phantom_eval(const struct rtp_phantom_truth *truth, const double p[3]);

/* Allocates and fills sizes[0]*sizes[1]*sizes[2] floats (x fastest).
 * Returns NULL with diag set on bad desc or no memory; free() it. */
float *rtp_phantom_make(const struct rtp_phantom_desc *desc, struct rtp_phantom_truth *truth,
                        struct rtp_diag *diag);

/* Fills out with the slices z0..z0+nz-1, rows j0..j0+nj-1 of the phantom
 * of t (filled by rtp_phantom_truth): out[((k - z0) * ny + j) * nx + i] for
 * the rows asked for, other rows untouched; so a writer can stream a volume
 * by slabs and split a slab's rows over threads. The range must lie in the
 * volume (asserted). */
void rtp_phantom_fill(const struct rtp_phantom_truth *t, uint32_t z0, uint32_t nz, uint32_t j0,
                      uint32_t nj, float *out);

/* Converts n floats to type: dst = round((v - lo) / (hi - lo) * max),
 * clamped to [0, max], max = 255 (u8), 65535 (u16), 32767 (i16); f32
 * copies. Returns 0, or RTP_EINVAL for another type or hi <= lo. */
int rtp_phantom_convert(const float *src, size_t n, enum rtp_voxel type, double lo, double hi,
                        void *dst);

/* Kind names "sphere", "torus", "shells", "ml", "head"; parse returns
 * RTP_PHANTOM_UNKNOWN for an unknown name; name returns NULL. */
enum rtp_phantom_kind rtp_phantom_kind_parse(const char *s);
const char *rtp_phantom_kind_name(int kind);

#endif
