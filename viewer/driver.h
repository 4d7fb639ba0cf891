/* viewer/driver: the frame driver shared by rtp-snap and rtp-viewer. Owns the
 * viewer's sockets, the ready handshake, VOLUME_INFO, FRAME_REQ building
 * (tiles, cost-balanced kd tiles, bricks), frames in flight and their
 * re-publishing, per-rank liveness and the ranks left out of the table.
 * Never blocks longer than the timeout a call is given. */
#ifndef RTP_VIEWER_DRIVER_H
#define RTP_VIEWER_DRIVER_H

#include <stdbool.h>
#include <stdint.h>

#include "proto/proto.h"

/* Zero value: defaults (endpoints are required). */
struct rtp_driver_desc {
    const char *pub_ep;      /* PUB bind: FRAME_REQ, HEARTBEAT */
    const char *frames_ep;   /* PULL bind: FRAME from the compositor */
    const char *ctl_ep;      /* PULL bind: HELLO/HEARTBEAT/BYE/ERROR */
    const char *loader_ep;   /* REQ connect: VOLUME_INFO */
    uint32_t nraycasters;    /* ranks 0..n-1 must say HELLO; 0 means 1 */
    uint32_t max_in_flight;  /* FRAME_REQs without a FRAME yet; 0 means 2 */
    uint32_t max_msg_mb;     /* largest FRAME accepted; 0 means 256 MiB */
    uint32_t frame_grace_ms; /* a frame not back this long after its
                                deadline is lost (compositor gone); 0: 10 s */
    bool no_balance;         /* screen space: equal near-square tiles instead
                                of a kd split sized from measured cost */
    int verbose;
};

/* What the user sees; rtp_driver_submit turns it into a FRAME_REQ. */
struct rtp_view {
    float eye[3], center[3], up[3];
    float fov_deg;                         /* 0: 45 */
    uint32_t width, height;                /* 0: 512 */
    uint32_t nsurf;                        /* surfaces shown; 0 means 1: surf[0] as given */
    struct rtp_surface surf[RTP_SURF_MAX]; /* iso in data units */
    uint32_t nth;                          /* 0: 1 */
    enum rtp_shade shade;                  /* UNKNOWN: phong */
    enum rtp_filter filter;                /* UNKNOWN: cubic */
    enum rtp_decomp decomp;                /* UNKNOWN: screen */
    float step;                            /* voxels; 0: 0.5 */
    uint32_t region_origin[3];
    uint32_t region_size[3]; /* all 0: origin 0, VOLUME_INFO.expected */
    uint32_t deadline_ms;    /* 0: adaptive (see rtp_driver_deadline_ms) */
    uint8_t flags;           /* RTP_FRAME_LOWRES, RTP_FRAME_NO_SKIP */
};

/* Handshake progress, see rtp_driver_poll. */
enum rtp_driver_state {
    RTP_DRIVER_UNKNOWN = 0,
    RTP_DRIVER_WAITING, /* peers not all ready yet */
    RTP_DRIVER_READY,   /* every peer said HELLO and VOLUME_INFO is known */
    RTP_DRIVER_COUNT
};

struct rtp_driver;

/* Binds the viewer's sockets, connects to the loader and asks for
 * VOLUME_INFO. NULL with diag naming the endpoint on failure. */
struct rtp_driver *rtp_driver_create(const struct rtp_driver_desc *desc, struct rtp_diag *diag);
/* Sends nothing further, closes everything; NULL-safe, sets *d = NULL. */
void rtp_driver_destroy(struct rtp_driver **d);

/* Does all pending socket work, waiting at most timeout_ms (0: poll) for
 * something to arrive: HELLO/HEARTBEAT/BYE/ERROR, VOLUME_INFO, FRAMEs, and
 * while WAITING the 100 ms handshake heartbeat on PUB (once READY, a PUB
 * heartbeat a second while a peer is silent and no FRAME_REQ went out,
 * at most 6 in a row, so a restarted stage can say HELLO). A FRAME_REQ
 * still unanswered RTP_DRIVER_REPUB_MIN_MS after its deadline is published
 * again, same frame id and table, then at doubling intervals up to
 * RTP_DRIVER_REPUB_MAX_MS, and again 20 ms after the compositor's
 * heartbeats resume from a silence (a stalled subscriber loses what was
 * published while its connection was down). Returns 1 when a new
 * frame arrived (see rtp_driver_frame; one frame per call, so call again
 * with timeout 0 to drain and show the newest), 0 when not, or a negative
 * code: a
 * stage sent ERROR, or the frame in flight longest waited more than its
 * deadline plus frame_grace_ms (diag names who is missing; that frame is
 * forgotten, so a GUI may go on). */
int rtp_driver_poll(struct rtp_driver *d, int timeout_ms, struct rtp_diag *diag);

/* Polls until READY or timeout_ms; RTP_ETIMEOUT with diag naming every
 * missing stage ("raycaster rank 1 (no HELLO)", "loader (no VOLUME_INFO)"). */
int rtp_driver_wait_ready(struct rtp_driver *d, int timeout_ms, struct rtp_diag *diag);

enum rtp_driver_state rtp_driver_state(const struct rtp_driver *d);

/* The loader's VOLUME_INFO (hist points into driver memory), NULL before. */
const struct rtp_volume_info *rtp_driver_volume(const struct rtp_driver *d);

/* The default viewing direction, centre to eye (right, front, above for
 * RAS-ordered scans such as NIfTI brains). */
#define RTP_VIEW_DIR_X 1.0
#define RTP_VIEW_DIR_Y 2.0
#define RTP_VIEW_DIR_Z 0.5

/* Fills v with defaults that frame the whole displayed region: fov 45,
 * 512x512, phong, cubic, screen, step 0.5, nth 1, up = +Z, centre and eye
 * as rtp_driver_frame_view, one surface (nsurf 1) in rtp_surf_palette[0]
 * at opacity 1 with its iso from the histogram (Otsu's threshold
 * between background and object, in data units; 30% of the range without
 * a histogram). Needs VOLUME_INFO. */
void rtp_driver_default_view(const struct rtp_driver *d, struct rtp_view *v);

/* Sets v's centre to the centre of v's region (its default when the
 * region is 0) and the eye on RTP_VIEW_DIR at radius / sin(fov/2), so the
 * region's bounding sphere just fits the vertical field of view. */
void rtp_driver_frame_view(const struct rtp_driver *d, struct rtp_view *v);

/* Builds the FRAME_REQ for v into *req, for the ranks in the table (see
 * rtp_driver_out): screen space, a kd split (rtp_driver_kd) sized from the
 * cost map that every complete frame updates (uniform until one came back,
 * or after the image's aspect changed), or with desc.no_balance the
 * near-square tile grid; object space, bricks by recursive bisection of
 * the region along its longest axis, one per rank in the table. Returns 0
 * or RTP_EINVAL (diag: the field and value). */
int rtp_driver_build_req(const struct rtp_driver *d, const struct rtp_view *v, uint64_t frame_id,
                         struct rtp_frame_req *req, struct rtp_diag *diag);

/* Ranks the assignment table is built for: raycaster ranks 0..n-1 minus
 * those out (rtp_driver_out), or all of them when every rank is out (those
 * frames then come back degraded naming them). */

/* The assignment tables, pure: n tiles of a width x height image (a
 * near-square grid: round(sqrt(n)) rows, the first n % rows rows one tile
 * wider, ranks row by row from the top left), or n bricks of the region
 * origin/size by recursive bisection along the longest axis in world units
 * (spacing), n/2 : n - n/2 at the proportional voxel plane. out has room for
 * n entries. Returns 0, or RTP_EINVAL/RTP_ERANGE when the image or region
 * is too small or n is out of 1..RTP_ASSIGN_MAX. */
int rtp_driver_tiles(uint32_t n, uint32_t width, uint32_t height, struct rtp_assign *out,
                     struct rtp_diag *diag);
int rtp_driver_bricks(uint32_t n, const uint32_t origin[3], const uint32_t size[3],
                      const float spacing[3], struct rtp_assign *out, struct rtp_diag *diag);

/* Screen-space load balance: a cost map of RTP_DRIVER_MAP_BINS x
 * RTP_DRIVER_MAP_BINS equal bins over the image (row-major, bin (i, j) at
 * map[j * RTP_DRIVER_MAP_BINS + i] covers the fractions [i/B, (i+1)/B) x
 * [j/B, (j+1)/B) of width and height), each the cost measured to fall in it,
 * and a kd split sized from it. */
#define RTP_DRIVER_MAP_BINS 64
#define RTP_DRIVER_DAMPING 0.15f /* share of the previous cut kept per frame */

/* One cut of a kd split, in the split's preorder: along axis (0: x, the
 * line x = const; 1: y), at fraction at of the parent rectangle's extent
 * along that axis (before rounding to a pixel). */
struct rtp_driver_cut {
    float at;
    uint8_t axis;
};

/* Folds one frame's measurement into the map (RTP_DRIVER_MAP_BINS^2 bins),
 * pure: tiles[0..n-1] (pixel boxes x, y, w, h of a width x height image,
 * a partition of it) cost cost[0..n-1] (non-finite or negative count as 0).
 * The bins under each tile are scaled so that their share under it adds
 * up to its cost (a tile over bins that hold nothing yet spreads its cost
 * evenly over its area; a bin cut by a tile boundary is taken as uniform),
 * so the map matches the newest frame tile by tile and keeps the shape it
 * had inside each tile (the driver's: rtp_driver_map_model of the same
 * frame; without depth, what older frames saw, which sharpens as
 * boundaries move, where a single uniform-per-tile guess makes two tiles
 * trade places every frame: a 2-strip split on a bump of cost oscillated
 * by 33 of 512 pixels forever). Returns 0, or RTP_EINVAL when a tile is
 * empty or outside the image (diag names it). */
int rtp_driver_map_update(float *map, uint32_t width, uint32_t height,
                          const struct rtp_assign *tiles, const float *cost, uint32_t n,
                          struct rtp_diag *diag);

/* The shape of a frame's cost, pure: map (RTP_DRIVER_MAP_BINS^2 bins) gets
 * per bin the number of its pixels, a pixel with a hit (finite depth;
 * width x height f32 as a FRAME carries it) counting hit_cost. The driver
 * rescales it tile by tile to the measured costs (rtp_driver_map_update):
 * the newest frame's picture says where inside a tile its cost lies.
 * Measured (104 kd tiles of the 512^2 head orbit, 4 ranks, one llvmpipe
 * thread each; least squares of cpu_ms on the tiles' pixels): 2.7 us per
 * pixel with a hit, 0.23 us per other pixel, correlation 0.86 (0.81 for
 * the area alone). With the shape kept from older frames instead, cuts
 * through the head's middle moved cost 3x faster than the map predicted
 * and the split swung with a period of 4 frames: busiest/mean 1.18-1.25
 * against 1.06-1.11 with this model (the 2x2 grid 1.08-1.09). */
#define RTP_DRIVER_HIT_COST 10.0f
void rtp_driver_map_model(const uint8_t *depth, uint32_t width, uint32_t height, float hit_cost,
                          float *map);

/* The pixel-ray basis of req (docs/CONVENTIONS.md): the ray of the pixel
 * at ndc (nx, ny) runs along f + nx ra + ny ua from req's eye (f the unit
 * view direction, ra and ua the image plane's axes scaled by the aspect
 * and tan(fov / 2)). False for a degenerate camera or an empty image. */
bool rtp_driver_ray_basis(const struct rtp_frame_req *req, double f[3], double ra[3], double ua[3]);

/* The map before any frame is measured, pure: per bin its pixels, those
 * whose ray (the bin's centre, docs/CONVENTIONS.md) meets req's region box
 * (voxels times spacing) counting hit_cost, as rtp_driver_map_model counts
 * a hit. Pixels beside the volume cost next to nothing (the proxy pass
 * rejects them before the shader), so equal tiles of 8 gave 4 ranks 1 ms
 * of a frame's 50 (the head at 512^2); a box holding the eye or behind it
 * gives a uniform map. */
void rtp_driver_map_prior(const struct rtp_frame_req *req, const float spacing[3], float hit_cost,
                          float *map);

/* The loader's coarse max grid of the whole volume (OCC_GRID for
 * OCC_MAX_REQ, docs/PROTOCOL.md): block (bx, by, bz) covers voxels
 * [b B, (b + 1) B) per axis, and no value a sample inside it reads is above
 * its max (served units). */
struct rtp_driver_grid {
    uint32_t block;    /* B, voxels */
    uint32_t dims[3];  /* blocks per axis */
    const float *maxs; /* dims[0] * dims[1] * dims[2], x fastest */
};

/* The cost map of req's view before it is rendered, pure (viewer/geomap.c):
 * the rays through the bins' corners (docs/CONVENTIONS.md's pixel rays at
 * ndc x = 2 k / B - 1, y = 1 - 2 j / B for k, j in 0..B); a bin whose 4
 * corners cost alike gets its pixels times that, one where they differ (on
 * an edge of the box or of the blocks below) the mean of 2x2 rays inside
 * it (at x = 2 (k + 1/4 or 3/4) / B - 1, y likewise). Against 2x2 rays
 * in every bin (busiest/mean of 8 ranks on the 512^2 head, 3 runs each):
 * the corners alone 1.145 against 1.119, with the edge bins refined 1.156
 * against 1.143 and 4 ranks 1.057 against 1.073 (alike, within the runs'
 * spread), in 0.4-0.5 ms of the driver's time a frame against 1.0-1.3. A
 * ray costs RTP_DRIVER_GEO_PX, plus RTP_DRIVER_GEO_BOX where it meets
 * req's region box (voxels times spacing), plus RTP_DRIVER_GEO_ACTIVE
 * where inside the box it meets a block of g whose max is at or above thr
 * (the served value of the surface: a block the surface may pass through,
 * where the ray hits it or marches on past the skipped blocks). Unlike a frame's picture
 * (rtp_driver_map_model) it is the view about to be rendered, not one 1-2
 * frames old: 22.5-45 degrees on a 16-frame orbit. The weights are least
 * squares of cpu_ms over 840 kd tiles of the 512^2 head orbit (2, 4 and 8
 * ranks, one llvmpipe thread each): 0.162 us per pixel whose ray meets the
 * box, 0.751 more where it meets such a block, and 1.2 ms per framelet
 * (which equal shares of the rank count divide alike); mean error 7 % a
 * tile, where the same tile's cpu_ms varies by 2-8 % from frame to frame
 * on these shared cores. A pixel beside the box costs next to nothing (the
 * proxy pass rejects it), but not nothing. False (map untouched) for a
 * degenerate camera, an empty grid or a non-finite thr. */
#define RTP_DRIVER_GEO_PX 0.08f
#define RTP_DRIVER_GEO_BOX 1.0f
#define RTP_DRIVER_GEO_ACTIVE 4.6f
bool rtp_driver_map_geo(const struct rtp_frame_req *req, const float spacing[3],
                        const struct rtp_driver_grid *g, float thr, float *map);

/* The kd split, pure: n tiles of a width x height image, out[0..n-1] (rank
 * k for tile k, boxes x, y, w, h), by recursive cuts of a rectangle along
 * its longer axis (x on a tie) into a side of n/2 and one of n - n/2 tiles,
 * at the place where the map's cost (map may be NULL: uniform; each bin at
 * least 2 % of the mean, since background still marches its rays; cost
 * uniform within a bin) divides in that ratio, at least one pixel per tile
 * of a side along the cut axis. For n = 4 on a uniform map that is the
 * 2x2 grid. prev (n - 1 cuts in preorder, may be NULL) is the split given
 * out last for the same ranks: a cut along the same axis as prev's moves
 * only (1 - damping) of the way from it to the target, so a noisy
 * measurement does not make the split oscillate; damping in [0, 1).
 * cuts (room for n - 1, may be NULL) gets the cuts made. Returns 0, or
 * RTP_EINVAL when max(width, height) < n or n is out of 1..RTP_ASSIGN_MAX
 * (diag names the sizes). */
int rtp_driver_kd(uint32_t n, uint32_t width, uint32_t height, const float *map,
                  const struct rtp_driver_cut *prev, float damping, struct rtp_assign *out,
                  struct rtp_driver_cut *cuts, struct rtp_diag *diag);

/* Object-space load balance: a cost map of RTP_DRIVER_VMAP_BINS^3 equal
 * bins over the volume (bin (i, j, k) at map[(k * B + j) * B + i] covers
 * the fractions [i/B, (i+1)/B) of its x size, and so on), each the cost
 * measured to fall in it, and a kd split of the region sized from it. */
#define RTP_DRIVER_VMAP_BINS 32

/* One cut of a brick split, in the split's preorder: across axis (0..2),
 * at voxel plane at of the volume, unchanged for the last age splits. */
struct rtp_driver_bcut {
    uint32_t at;
    uint16_t age;
    uint8_t axis;
};

/* The brick split, pure: n bricks of the region origin/size (voxels of a
 * volume of vsize voxels, spacing), out[0..n-1] (rank k for brick k), by
 * recursive cuts of a box into a side of n/2 and one of n - n/2 bricks.
 * view (NULL: none) holds per axis the largest |d_axis| of the recent unit
 * view directions. Without it each cut goes across the longest axis (world
 * units, the lowest on a tie), as rtp_driver_bricks'. With it, among the
 * axes that leave both sides 8 voxels thick (any of 2 voxels or more where
 * none does), and of those the ones every view looks across (view <= 0.5)
 * where there are any, the cut takes the axis whose plane the views see
 * least of: the box's cross-section (world units) times view[axis] (within
 * 5 % of the least, the one with the smaller view[axis]). Across
 * an axis looked across, or without view, the plane is where the map's
 * cost (NULL: the voxel count; each bin at least 2 % of the mean) divides
 * in the sides' ratio; along a view it halves the voxels; each side keeps
 * 8 voxels per brick where the box is 8 n long, else 8 where it is 16
 * long, else a voxel. prev (n - 1 cuts, may be NULL) is
 * the split given out last for the same ranks and region: a cut keeps its
 * axis unless another one's plane is seen 30 % less, and its plane while
 * neither side's predicted cost is 15 % over its share and against moves
 * of one voxel; one plane at most moves per split (the first in preorder),
 * none while a cut of prev is younger than 2 splits; a box whose bricks hold more
 * than 16 Mi voxels each keeps both while its axis is allowed. Without map
 * and view this is
 * rtp_driver_bricks' split. cuts (room for n - 1, may be NULL) gets the
 * cuts made. Returns 0, or RTP_EINVAL/RTP_ERANGE as rtp_driver_bricks,
 * RTP_ENOMEM. */
int rtp_driver_bricks_kd(uint32_t n, const uint32_t origin[3], const uint32_t size[3],
                         const float spacing[3], const uint32_t vsize[3], const float *map,
                         const float view[3], const struct rtp_driver_bcut *prev,
                         struct rtp_assign *out, struct rtp_driver_bcut *cuts,
                         struct rtp_diag *diag);

/* Folds one frame's measurement into the volume's map, pure: bricks[0..n-1]
 * (voxel boxes inside the volume vsize) cost cost[0..n-1]; each brick's
 * bins are scaled so that their shares inside it add up to its cost
 * (spread by volume where the map had nothing); bins outside every brick
 * keep theirs. Returns 0, RTP_EINVAL for an empty brick or one outside the
 * volume (diag names it), RTP_ENOMEM. */
int rtp_driver_vmap_update(float *map, const uint32_t vsize[3], const struct rtp_assign *bricks,
                           const float *cost, uint32_t n, struct rtp_diag *diag);

/* Where a frame's cost lies in the volume, pure: map (RTP_DRIVER_VMAP_BINS^3)
 * gets hit_cost in the bin of each hit of the picture (depth: width x
 * height f32 ray distances of the frame req asked for; every pixel, or
 * every k-th each way above 64k pixels), 0 elsewhere. In object space a
 * ray costs most in the brick that holds its hit: the bricks before it
 * skip empty space, those behind are culled. */
void rtp_driver_vmap_model(const uint8_t *depth, const struct rtp_frame_req *req,
                           const float spacing[3], const uint32_t vsize[3], float hit_cost,
                           float *map);

/* Tells the driver the views to come (rtp-snap's orbit, v[0..n-1]): the
 * object-space brick split counts them among the recent views, as if
 * submitted, so the first frames are already cut for the path (an orbit
 * around z gets slabs across z at its first frame, not at its second, when
 * every rank fetches a new brick). The newest 8 count. */
void rtp_driver_expect_views(struct rtp_driver *d, const struct rtp_view *v, uint32_t n);

/* True when a FRAME_REQ may go out now: READY and fewer than max_in_flight
 * frames outstanding; with balanced screen tiles, the second waits until
 * the first has come back (its picture sizes the next split). */
bool rtp_driver_can_submit(const struct rtp_driver *d);

/* Publishes a FRAME_REQ for v. Returns 0 with *frame_id set, RTP_ETIMEOUT
 * when the in-flight window is full (try again after a poll), or an error. */
int rtp_driver_submit(struct rtp_driver *d, const struct rtp_view *v, uint64_t *frame_id,
                      struct rtp_diag *diag);

/* The newest frame received (never an older one after a newer). Pointers
 * stay valid until the next rtp_driver_poll that returns 1, or destroy.
 * NULL before the first frame. *latency_ms (may be NULL) gets submit ->
 * receive of that frame. */
const struct rtp_frame *rtp_driver_frame(const struct rtp_driver *d, float *latency_ms);

/* Frames submitted and not yet answered. */
uint32_t rtp_driver_in_flight(const struct rtp_driver *d);

/* Reassignment (the table is rebuilt for every FRAME_REQ, so moving work is
 * a table change). A raycaster rank goes out of the table when it is not
 * alive (BYE, no HELLO/HEARTBEAT for 1 s) or its framelet was missing from
 * RTP_DRIVER_MISS_OUT degraded frames in a row that some other rank made;
 * its tiles or bricks go to the live ranks (bricks: the region re-split
 * into as many bricks as ranks are in). It comes back when it is alive and
 * said HELLO again, or has been alive for a probation of 500 ms, doubling
 * with each exclusion within 30 s up to 8 s, counted from when it went
 * out or from its first heartbeat after a silence, whichever is later. The
 * first FRAME_REQ after a rank came back (and in object space after any
 * change) gets a deadline of at least 2 s unless the view fixes one: new
 * bricks and a restarted rank's shaders take longer than a frame. */
#define RTP_DRIVER_MISS_OUT 2
#define RTP_DRIVER_REPUB_MIN_MS 100  /* first re-publish: deadline + max(this, deadline/2) */
#define RTP_DRIVER_REPUB_MAX_MS 1000 /* re-publish intervals double up to this */

/* Writes the ranks now out of the table into ranks (room for cap) and
 * returns how many there are (may exceed cap). */
uint32_t rtp_driver_out(const struct rtp_driver *d, uint32_t *ranks, uint32_t cap);

/* Counters since create: rank exclusions plus returns (table membership
 * changes), and FRAME_REQs published again. */
uint64_t rtp_driver_reassignments(const struct rtp_driver *d);
uint64_t rtp_driver_republished(const struct rtp_driver *d);

/* The deadline policy, for both viewers: the deadline the next FRAME_REQ
 * with these flags gets when the view leaves it 0: 1.3 times
 * the larger of the median cost of the last 15 complete frames and the
 * slowest of the last 3 (but at most 1.2x the median), plus 20 ms, at
 * least 50 ms; a frame's cost is the smaller of its latency (submit ->
 * FRAME) and the interval since the previous frame; 10000 ms until two frames have
 * come back (the first frames upload bricks and compile shaders). Previews
 * (RTP_FRAME_LOWRES) and full frames keep separate costs. While frames come back degraded
 * for want of a rank that still sends heartbeats (slow, not gone) it grows by 1.5x per frame, at
 * most 8x, back to 1x on a complete frame. The compositor counts it from the FRAME_REQ's arrival.
 */
uint32_t rtp_driver_deadline_ms(const struct rtp_driver *d, uint8_t flags);

/* Sorts v[0..n-1] in place and returns its median (the mean of the two
 * middle values when n is even), 0 when n is 0. */
float rtp_driver_median(float *v, uint32_t n);

/* Liveness: true when rank's last HELLO/HEARTBEAT is under 1 s old and it has
 * not said BYE. role RTP_ROLE_RAYCASTER takes a rank, others use 0. */
bool rtp_driver_peer_alive(const struct rtp_driver *d, enum rtp_role role, uint32_t rank);

/* Writes a comma list of missing or stale peers into buf ("" when none). */
void rtp_driver_missing(const struct rtp_driver *d, char *buf, size_t cap);

#endif
