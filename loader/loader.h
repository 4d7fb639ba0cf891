/* loader: rtp-loader's modules — volume readers (seed raw, plain raw, NRRD,
 * NIfTI), conversion to served voxels (quantization, histogram), the shared
 * memory segment, and the REP server answering VOLUME_INFO and BRICK. */
#ifndef RTP_LOADER_H
#define RTP_LOADER_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "proto/proto.h"
#include "proto/shm.h"

/* ---- volume readers (volume.c dispatching to volume_nrrd.c and
 * volume_nifti.c, all on volume_io.c; their private parts: volume_int.h) */

enum rtp_volume_format {
    RTP_VOLUME_FORMAT_UNKNOWN = 0, /* auto: extension and magic */
    RTP_VOLUME_FORMAT_SEED,
    RTP_VOLUME_FORMAT_RAW,
    RTP_VOLUME_FORMAT_NRRD,
    RTP_VOLUME_FORMAT_NIFTI,
    RTP_VOLUME_FORMAT_META,  /* MetaImage .mha / .mhd */
    RTP_VOLUME_FORMAT_DICOM, /* a folder, one file of a series, a multi-frame file */
    RTP_VOLUME_FORMAT_COUNT
};

/* "seed", "raw", "nrrd", "nifti", "meta", "dicom"; "auto" parses to UNKNOWN, anything else
 * to RTP_VOLUME_FORMAT_COUNT. */
enum rtp_volume_format rtp_volume_format_parse(const char *s);

/* How to read a file; the zero value means: detect the format, seed raw is
 * unsigned, spacing from the file (1,1,1 where it has none). */
struct rtp_volume_read_opts {
    enum rtp_volume_format format;
    bool is_signed;          /* seed raw: voxels are i8 / i16 */
    uint32_t raw_sizes[3];   /* plain raw: required */
    enum rtp_voxel raw_type; /* plain raw: required */
    bool raw_big_endian;     /* plain raw */
    uint64_t raw_skip;       /* plain raw: header bytes before the voxels */
    float spacing[3];        /* all > 0: overrides the file's spacing */
    const char *series;      /* DICOM: the SeriesInstanceUID to read when a
                              * folder holds several (NULL: there must be one) */
    /* Called now and then while a compressed file is decompressed. */
    void (*progress)(void *user, double fraction);
    void *progress_user;
    /* Polled while decompressing: non-zero aborts with RTP_EINTR. */
    volatile int *stop;
};

/* A volume as read: voxels in the file's type and byte order, x fastest. */
struct rtp_volume {
    char source[RTP_STR_MAX + 1]; /* the path, for messages */
    char format[32];              /* "seed-raw", "raw", "nrrd", "nifti1", ... */
    uint32_t sizes[3];
    enum rtp_voxel type;
    bool big_endian;  /* byte order of data[] */
    float spacing[3]; /* > 0 */
    double slope;     /* data value = slope * stored + inter (NIfTI scl_*) */
    double inter;
    const uint8_t *data; /* nbytes = voxel count * rtp_voxel_size(type) */
    uint64_t nbytes;
    void *map_; /* owned: mmap of the file, or NULL */
    size_t map_len_;
    void *heap_;    /* owned: malloc'ed voxels, or NULL */
    char note[256]; /* a reader's remark for the user (a type converted), or "" */
    /* More "key: value\n" lines for --info from the reader (DICOM: series,
     * modality, transfer_syntax, slices), or "" */
    char info_extra[512];
};

/* Reads path into *out (zeroed first). Checks every header field and the
 * byte count against the file's size before anything is allocated; a
 * gzip'd file may not claim more than deflate's 1032:1 ratio allows.
 * Returns 0, or RTP_EIO (cannot open/read), RTP_EFORMAT (malformed or
 * truncated), RTP_ERANGE (sizes), RTP_EUNSUP (type), RTP_ENOMEM, with diag
 * naming the file, the field and the value. *out owns its memory: free it
 * with rtp_volume_free, also after a failure (harmless). */
int rtp_volume_read(const char *path, const struct rtp_volume_read_opts *opts,
                    struct rtp_volume *out, struct rtp_diag *diag);
void rtp_volume_free(struct rtp_volume *v);

/* The format rtp_volume_read would pick for path (auto detection). */
enum rtp_volume_format rtp_volume_detect(const char *path);

/* Voxel count (sizes multiplied, no overflow up to 16384^3). */
uint64_t rtp_volume_count(const struct rtp_volume *v);
/* Stored value of voxel (x, y, z) as a double (byte order applied, slope
 * not applied). The caller keeps x, y, z inside the sizes (asserted). */
double rtp_volume_at(const struct rtp_volume *v, uint32_t x, uint32_t y, uint32_t z);

/* "12 MiB", "2.0 GiB": for messages. */
const char *rtp_volume_bytes_str(uint64_t n, char buf[32]);

/* ---- served voxels (quantize.c) ---------------------------------------- */

struct rtp_serve_opts {
    bool keep_type;   /* -q false: serve U8/U16/F32 without quantizing */
    bool window;      /* --window given: map [lo, hi] instead of range */
    double window_lo; /* data units (slope applied) */
    double window_hi;
    /* give the source's pages back (madvise MADV_DONTNEED) as each chunk is
     * converted, so the process holds about one volume at its peak, not
     * the source and the segment (4.2 -> 2.1 GB for 1024^3 u16 -q false);
     * v->data must not be read after rtp_volume_serve then */
    bool release_source;
};

#define RTP_LOADER_HIST_BINS 256

/* What conversion yields, besides the voxels. */
struct rtp_served {
    enum rtp_voxel type; /* U8, U16 or F32 */
    uint8_t bits;
    double range[2]; /* data min, max (slope applied; finite values) */
    double scale;    /* data value = offset + scale * served */
    double offset;
    double hist_lo, hist_hi; /* served values the bins cover */
    uint32_t hist[RTP_LOADER_HIST_BINS];
    uint64_t nonfinite; /* f32 NaN/inf voxels (served as lo) */
};

/* Data range of v (stored units, non-finite values skipped); fills
 * range[0..1]. Returns RTP_EFORMAT when an f32 volume has no finite value. */
int rtp_volume_range(const struct rtp_volume *v, double range[2], uint64_t *nonfinite,
                     struct rtp_diag *diag);

/* Served type of v under opts. */
enum rtp_voxel rtp_served_type(const struct rtp_volume *v, const struct rtp_serve_opts *opts);

/* Converts v into dst (capacity rtp_volume_count * served voxel size) and
 * fills *s: quantized to U8 over the data range or window unless
 * keep_type; served = round((value-lo)/(hi-lo)*255) clamped to [0, 255].
 * progress, when set, gets fractions in [0, 1]. stop, when non-NULL, is
 * polled: a non-zero value aborts with RTP_EINTR. */
int rtp_volume_serve(const struct rtp_volume *v, const struct rtp_serve_opts *opts, void *dst,
                     struct rtp_served *s, void (*progress)(void *user, double fraction),
                     void *user, volatile int *stop, struct rtp_diag *diag);

/* ---- smoothing (smooth.c) --------------------------------------------- */

/* An axis whose sigma is below this many voxels is left alone: the
 * Gaussian's side taps weigh under 1e-21 there. */
#define RTP_SMOOTH_MIN_VOXELS 0.1

/* What rtp_volume_smooth did, for the load line. */
struct rtp_smoothed {
    double sigma_vox[3]; /* per axis, voxels; 0: the axis was left alone */
    uint32_t radius[3];  /* taps each side of the centre (ceil(3 sigma),
                          * at most size - 1: the rest fold into the edge) */
    int threads;
    double ms; /* 0 when nothing was done */
};

/* --smooth SIGMA: convolves v with a normalized Gaussian of SIGMA world
 * units, separable, per axis sigma / spacing voxels, radius ceil(3 sigma),
 * edges clamped (the edge voxel replicated); an axis under
 * RTP_SMOOTH_MIN_VOXELS is left alone. Works on the stored values (slope
 * and inter still apply); f32 NaN/inf become the finite minimum first.
 * The result replaces v's voxels (v owns it; the file's mapping is
 * released) in out_type: F32, or v->type rounded to nearest and clamped.
 * threads 0: one per online CPU (at most 64); the result does not depend
 * on it. SIGMA 0, or every axis under the minimum, leaves v untouched.
 * Returns 0, RTP_EINVAL (SIGMA negative, not finite or more than the
 * volume's largest extent, the message naming --smooth and the value),
 * RTP_ENOMEM, RTP_EINTR (*stop became non-zero), with diag; v is
 * untouched on failure. progress gets fractions in [0, 1]. */
int rtp_volume_smooth(struct rtp_volume *v, double sigma, enum rtp_voxel out_type, int threads,
                      struct rtp_smoothed *info, void (*progress)(void *user, double fraction),
                      void *user, volatile int *stop, struct rtp_diag *diag);

/* ---- shared memory (shm.c) --------------------------------------------- */

/* The segment's layout and header (struct rtp_shm_header, RTP_SHM_MAGIC,
 * RTP_SHM_HEADER_SIZE) are the contract with its readers: proto/shm.h. */
struct rtp_shm {
    char name[RTP_SHM_NAME_MAX + 1]; /* "/rtpara-<uid>-<session>" */
    int fd;
    uint8_t *base; /* mapping, read-write */
    uint64_t size;
    struct rtp_shm_header *hdr;
    uint8_t *voxels; /* base + header_size */
    bool linked;     /* the name still exists and is ours to unlink */
    bool nospace;    /* rtp_shm_create failed for want of space in /dev/shm */
};

/* Checks a session name ([A-Za-z0-9._-]{1,40}). */
bool rtp_shm_session_ok(const char *session);
/* Builds the segment name for this user and session. */
int rtp_shm_name(const char *session, char name[RTP_SHM_NAME_MAX + 1], struct rtp_diag *diag);
/* Unlinks this user's rtpara segments whose creator is gone, reporting
 * each on stderr; returns how many were reaped (never fails). */
int rtp_shm_reap(void);
/* Creates the segment (O_CREAT|O_EXCL, 0600) for sizes/type and writes the
 * header (ready = 0). Checks the free space in /dev/shm first (statvfs) and
 * allocates every page (posix_fallocate), so a full tmpfs is an error here,
 * never a SIGBUS later. Returns 0, RTP_EEXIST (a live one has the name) or
 * RTP_ESHM with diag (and shm->nospace set when space was short). *shm is valid for rtp_shm_destroy
 * either way. */
int rtp_shm_create(struct rtp_shm *shm, const char *session, const uint32_t sizes[3],
                   enum rtp_voxel type, uint64_t generation, struct rtp_diag *diag);
/* Unmaps, closes and (if still ours) unlinks. Safe to call twice. */
void rtp_shm_destroy(struct rtp_shm *shm);

/* ---- bricks (serve.c) -------------------------------------------------- */

/* What the loader serves: the volume's description and the segment. */
/* ---- occlusion grid (occ.c) ------------------------------------------ */

/* The coarse min and max grids OCC_GRID carries (struct rtp_occ_grid). */
struct rtp_occ {
    uint32_t block, dims[3];
    uint8_t *mins_le; /* dims[0]*dims[1]*dims[2] little-endian f32, owned */
    uint8_t *maxs_le; /* the same of maxima, owned */
    double ms;        /* the build's wall time */
};

/* Blocks per axis aimed at: the grid stays near 64^3 blocks (1 MiB). */
#define RTP_OCC_TARGET_DIM 64
#define RTP_OCC_BLOCK_MIN 8
/* The block size for a volume: max(8, ceil(largest size / 64)). */
uint32_t rtp_occ_block_for(const uint32_t sizes[3]);

/* Builds *o over the served voxels (sizes, x fastest, in type): per block
 * of `block` voxels the min and the max over [b B - 2, (b+1) B + 1] per
 * axis (clamped),
 * the voxels a cubic or trilinear sample anywhere in the closed block
 * reads. threads 0: one per online CPU (at most 16); the result does not
 * depend on it. *o is freed first. Returns 0, RTP_ERANGE (more than
 * RTP_OCC_CELLS_MAX blocks), RTP_EUNSUP or RTP_ENOMEM with diag. */
int rtp_occ_build(struct rtp_occ *o, const uint8_t *voxels, enum rtp_voxel type,
                  const uint32_t sizes[3], uint32_t block, int threads, struct rtp_diag *diag);
/* Frees o's grid (NULL-safe); o can be built again. */
void rtp_occ_free(struct rtp_occ *o);

struct rtp_loader_state {
    struct rtp_volume_info info; /* hist points at hist_le */
    uint8_t hist_le[RTP_LOADER_HIST_BINS * 4];
    const struct rtp_shm *shm; /* NULL: inline only */
    const uint8_t *voxels;     /* the served volume, x fastest */
    uint64_t generation;
    const struct rtp_occ *occ; /* NULL: OCC_REQ and OCC_MAX_REQ are refused */
};

/* Answers an OCC_REQ (max false: the mins) or an OCC_MAX_REQ (max true:
 * the maxes): an OCC_GRID pointing into st->occ, or an ERROR RTP_EUNSUP
 * when st has none. Pure: no socket. */
void rtp_loader_occ(const struct rtp_loader_state *st, const struct rtp_occ_req *req, bool max,
                    struct rtp_msg *reply);

/* Answers a BRICK_REQ: fills *reply (BRICK, or ERROR naming the field and
 * value). For INLINE, packs the voxels into *pack (grown as needed, kept)
 * and points reply->voxels at it. Pure: no socket. */
struct rtp_buf;
void rtp_loader_brick(const struct rtp_loader_state *st, const struct rtp_brick_req *req,
                      struct rtp_buf *pack, struct rtp_msg *reply);

/* Serves requests on rep (a bound ZMQ_REP) until rtp_net_stop; pushes a
 * HEARTBEAT on ctl (may be NULL) every RTP_HEARTBEAT_MS. Bad requests get an ERROR
 * and the loop goes on. Returns 0, or RTP_EZMQ when the socket fails. */
int rtp_loader_serve(struct rtp_loader_state *st, void *rep, void *ctl, struct rtp_diag *diag);

/* While the volume loads, a thread answers every request on rep with an
 * ERROR RTP_EBUSY "loading FILE: PHASE NN %" (clients ask again) and pushes
 * a HEARTBEAT on ctl (may be NULL) every RTP_HEARTBEAT_MS, so neither
 * raycasters nor the driver need a fixed wait for a big or slow input. The
 * sockets are the thread's until rtp_loader_busy_stop returns. */
struct rtp_loader_busy;
/* Starts it; NULL with diag when the thread cannot start. path: for texts. */
struct rtp_loader_busy *rtp_loader_busy_start(void *rep, void *ctl, const char *path,
                                              struct rtp_diag *diag);
/* Tells it what the loader does now (phase: a static string) and how far
 * (0..1). Called by the loading thread only. NULL-safe. */
void rtp_loader_busy_progress(struct rtp_loader_busy *b, const char *phase, double fraction);
/* Stops and joins it; NULL-safe, sets *b to NULL. code < 0: loading failed
 * with why; clients that were told "loading" get ERROR code why for up to
 * half a second first, so they report the loader's reason. */
void rtp_loader_busy_stop(struct rtp_loader_busy **b, int code, const char *why);

/* Clamps expected sizes (-s) to the volume: 0 or larger means the size. */
void rtp_loader_expected(const uint32_t sizes[3], const uint32_t want[3], uint32_t out[3]);

/* ---- the stage (loader.c) ---------------------------------------------- */

struct rtp_loader_desc {
    const char *path;
    struct rtp_volume_read_opts read;
    struct rtp_serve_opts serve;
    uint32_t expected[3]; /* -s; 0 = whole volume */
    const char *session;  /* NULL: the pid */
    const char *bind;     /* REP endpoint; NULL with info or load_only */
    const char *ctl;      /* PUSH endpoint for HELLO/HEARTBEAT/BYE */
    bool info;            /* print key: value lines and exit */
    bool load_only;       /* load, print load_ms, exit */
    int progress;         /* 0: when stderr is a tty, 1: always, -1: never */
    int test_delay_ms;    /* tests only: the load takes this much longer */
    double smooth;        /* --smooth SIGMA, world units; 0 = off */
    int smooth_threads;   /* 0: one per online CPU */
};

/* Runs the stage: reads desc->path, then prints its description (info),
 * or loads it into the segment and exits (load_only), or serves bricks on
 * desc->bind until SIGINT/SIGTERM; desc->bind is bound before loading and
 * answered with "loading" meanwhile (rtp_loader_busy_start). Zero fields of desc mean the defaults
 * noted above. The caller gives a path, something to do (info, load_only
 * or bind) and a window with lo < hi when window is set (asserted, as is a
 * NULL desc or diag). Returns 0, RTP_EINTR (stopped while loading), or
 * another negative RTP_E* code with diag naming the file or peer, the
 * field and the value; the reason also went to the driver as an ERROR on
 * ctl. Nothing is reported on stderr for the caller: that is main's. The
 * segment is unlinked on every return. */
int rtp_loader_run(const struct rtp_loader_desc *desc, struct rtp_diag *diag);

#endif
