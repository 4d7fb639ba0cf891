/* viewer/view: the front end rtp-snap and rtp-viewer share: the flags both
 * take, parsed in one place (opts.c) into a struct rtp_view_opts so the two
 * agree on names, ranges and defaults, and the image writers (image.c). */
#ifndef RTP_VIEWER_VIEW_H
#define RTP_VIEWER_VIEW_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "proto/proto.h"
#include "viewer/driver.h"

/* ---- options ------------------------------------------------------------ */

#define RTP_VIEW_TIMEOUT_MS 30000 /* handshake limit, both viewers */
#define RTP_VIEW_IN_FLIGHT 2      /* --in-flight's default, both viewers */
#define RTP_VIEW_IN_FLIGHT_MAX 16 /* --in-flight's upper bound */
#define RTP_VIEW_SIZE 512         /* image (window) side when --size is not given */

/* What the shared flags set; the zero value means defaults. */
struct rtp_view_opts {
    /* --pub, --frame-ep, --ctl, --loader (required), --raycasters,
     * --in-flight (0: the program's default, see its desc), --verbose */
    struct rtp_driver_desc drv;
    /* --fov, --size, --iso, --nth, --shade, --filter, --decomp, --step,
     * --region*, --eye, --center, --deadline-ms; fields left 0 take the
     * driver's defaults (rtp_view_opts_view) */
    struct rtp_view view;
    bool have_eye, have_center, have_iso;
    /* --iso, --opacity, --color: entries given (comma lists, one entry per
     * surface; view.surf[i] holds them); the rest take the defaults */
    uint32_t niso, nopacity, ncolor;
    bool have_region_size, have_region_origin;
    uint32_t timeout_ms; /* handshake limit; 0: RTP_VIEW_TIMEOUT_MS */
};

/* A flag of one program's own, beside the shared ones. */
struct rtp_view_flag {
    const char *name; /* "--out" */
    const char *alt;  /* another spelling ("-o"), or NULL */
    bool value;       /* takes a value ("--out DIR" or "--out=DIR") */
    int id;           /* handed to the program's callback */
};

/* Called for each of the program's own flags (val NULL for those without
 * a value). Returns 0 to go on, a positive number to stop parsing with it
 * (--help), or a negative RTP_E* code with diag set. */
typedef int (*rtp_view_flag_fn)(void *ctx, int id, const char *flag, const char *val,
                                struct rtp_diag *diag);

/* Parses argv[1..argc-1]: the shared flags into *o (which the caller has
 * zeroed), the program's own (own[0..nown-1]) through fn. Returns 0, fn's
 * positive stop value, or RTP_EINVAL with diag naming the flag and value
 * ("--nth '9': want 1..8"), an unknown flag or an unexpected argument.
 * Later flags override earlier ones. The endpoints are not checked here
 * (see rtp_view_opts_check). */
int rtp_view_opts_parse(struct rtp_view_opts *o, int argc, char **argv,
                        const struct rtp_view_flag *own, size_t nown, rtp_view_flag_fn fn,
                        void *ctx, struct rtp_diag *diag);

/* One shared flag: 0, 1 when flag is not a shared one, or RTP_EINVAL with
 * diag naming flag and value. val must be non-NULL for flags that take one
 * (rtp_view_opts_takes_value). */
int rtp_view_opts_set(struct rtp_view_opts *o, const char *flag, const char *val,
                      struct rtp_diag *diag);
/* True when flag is a shared flag taking a value. */
bool rtp_view_opts_takes_value(const char *flag);

/* RTP_EINVAL (diag: "--pub, --frame-ep, --ctl and --loader are required")
 * unless all four endpoints are set. */
int rtp_view_opts_check(const struct rtp_view_opts *o, struct rtp_diag *diag);

/* The --iso, --opacity and --color flags that give v's surfaces, as a
 * user would type them ("--iso 550,1750 --opacity 0.3,1 --color
 * d1806e,e6ccb3"), into buf (NUL-terminated, truncated to cap). */
void rtp_view_surfaces_flags(const struct rtp_view *v, char *buf, size_t cap);

/* The usage lines of the shared flags, for each program's --help. */
void rtp_view_opts_usage(FILE *f);

/* The handshake limit after defaults. */
uint32_t rtp_view_opts_timeout_ms(const struct rtp_view_opts *o);

/* The first view, once the driver is READY: the driver's default view
 * (rtp_driver_default_view), then the region (size: the flags', else
 * VOLUME_INFO's expected sizes, else the whole volume; origin: the flags',
 * else centred in the volume), re-framed for that region and the --fov,
 * then --center, --eye, --iso, --size, --nth, --shade, --filter, --decomp,
 * --step and --deadline-ms where given. The region is not clamped. The
 * surfaces: one per --iso entry (none given: one at the driver's default
 * isovalue), colour i from --color or rtp_surf_palette[i], opacity from
 * --opacity or rtp_surf_default_opacity(i). */
void rtp_view_opts_view(const struct rtp_view_opts *o, const struct rtp_driver *d,
                        struct rtp_view *v);

/* ---- images ------------------------------------------------------------- */

/* Writes an 8-bit RGB PNG atomically (path.tmp, then rename; the .tmp is
 * removed on failure). Row y starts at rgb + y * stride: a negative stride
 * with rgb at the last row writes bottom-up buffers (OpenGL's) top first.
 * Returns 0, RTP_EIO or RTP_ENOMEM with diag naming the file. */
int rtp_view_write_png(const char *path, const uint8_t *rgb, uint32_t w, uint32_t h,
                       ptrdiff_t stride, struct rtp_diag *diag);

/* PFM: "Pf" (1 channel) or "PF" (3), little-endian (scale -1), px rows top
 * first, written bottom to top as PFM requires; atomically as above. */
int rtp_view_write_pfm(const char *path, const float *px, uint32_t w, uint32_t h, int channels,
                       struct rtp_diag *diag);

#endif
