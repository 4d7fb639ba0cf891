/* viewer/gui: rtp-viewer, the GLFW window with the seed's GUI (sliders,
 * navigator, information) that drives frames like rtp-snap. The GUI logic
 * (camera, widget layout, hit testing, slider values, navigator drag, the
 * list of isosurfaces) is a set of pure functions here, tested without a
 * window (gui_logic.c). */
#ifndef RTP_VIEWER_GUI_H
#define RTP_VIEWER_GUI_H

#include <stdbool.h>
#include <stdint.h>

#include "proto/proto.h"
#include "viewer/view.h"

/* ---- options ------------------------------------------------------------ */

/* frames requested, not yet shown: rtp-snap's default too; the newest wins
 * (no RTP_FRAME_KEEP), so a second hides the transfer */
#define RTP_GUI_IN_FLIGHT RTP_VIEW_IN_FLIGHT
#define RTP_GUI_LOWRES_DIV 4  /* preview = window size / 4 */
#define RTP_GUI_MAX_FPS 60.0f /* redraw cap */

/* Everything rtp-viewer's command line sets; the zero value means defaults. */
struct rtp_gui_desc {
    /* the flags rtp-snap shares (viewer/view.h): endpoints (required),
     * ranks, the first view (--size is the window's), deadline, handshake
     * limit, frames in flight (0: RTP_GUI_IN_FLIGHT) */
    struct rtp_view_opts view;
    bool no_lowres;             /* never ask for previews while dragging */
    uint32_t lowres_div;        /* preview size divisor; 0: RTP_GUI_LOWRES_DIV */
    float max_fps;              /* redraw cap; 0: RTP_GUI_MAX_FPS */
    double quit_after_s;        /* exit after this long (tests); 0: never */
    const char *screenshot_dir; /* 0: "." */
    const char *trace_file;     /* append a line per FRAME_REQ sent */
    const char *stats_file;     /* rewritten 4x a second: counters, layout */
};

/* Runs the viewer until the window closes, `q`/Esc, a signal or
 * quit_after_s. Returns 0, or a negative RTP_E* code with diag naming the
 * file, display or stage at fault (no display, the handshake limit passed:
 * who is missing). Errors while running are shown and printed on stderr,
 * not returned. */
int rtp_gui_run(const struct rtp_gui_desc *desc, struct rtp_diag *diag);

/* ---- camera (orbit about the region centre) ----------------------------- */

struct rtp_gui_cam {
    float yaw, pitch; /* radians; eye direction from the target */
    float dist;       /* world units from the target */
    float pan[3];     /* world offset of the target from the region centre */
    float fov_deg;
};

/* Frames a sphere of `radius` (the region's bounding sphere): an oblique
 * view, +Z up, the sphere filling about 80% of the height. */
void rtp_gui_cam_reset(struct rtp_gui_cam *c, float radius, float fov_deg);
/* Eye, center and up (unit, orthogonal to the view) for region centre m. */
void rtp_gui_cam_pose(const struct rtp_gui_cam *c, const float m[3], float eye[3], float center[3],
                      float up[3]);
/* Right and up unit vectors of the view (world). */
void rtp_gui_cam_basis(const struct rtp_gui_cam *c, float right[3], float up[3]);
/* A mouse drag of (dx, dy) pixels (y down) in a window win_h tall: the
 * surface follows the mouse (dragging right turns the camera left, yaw
 * decreases; dragging down raises it, pitch increases); half the window
 * height turns 90 degrees. */
void rtp_gui_cam_rotate(struct rtp_gui_cam *c, float dx, float dy, int win_h);
/* Wheel: positive clicks move closer (distance x 0.9 per click). */
void rtp_gui_cam_zoom(struct rtp_gui_cam *c, float clicks, float min_dist, float max_dist);
/* Pan: the point under the mouse follows it (at the target's depth). */
void rtp_gui_cam_pan(struct rtp_gui_cam *c, float dx, float dy, int win_h);

/* ---- widgets ------------------------------------------------------------ */

/* The information block: 7 lines of state and one per surface. */
#define RTP_GUI_INFO_LINES (7 + RTP_SURF_MAX)

enum rtp_gui_widget {
    RTP_GUI_W_NONE = 0,
    RTP_GUI_W_ISO,     /* the selected surface's isovalue (one knob per surface) */
    RTP_GUI_W_OPACITY, /* the selected surface's opacity, 0..1 */
    RTP_GUI_W_SIZE_X,
    RTP_GUI_W_SIZE_Y,
    RTP_GUI_W_SIZE_Z,
    RTP_GUI_W_NTH,
    RTP_GUI_W_NAV, /* the navigator (an axis of the blue box, see nav_hit) */
    RTP_GUI_W_COUNT
};
#define RTP_GUI_NSLIDERS 6 /* ISO .. NTH */

struct rtp_gui_rect {
    float x, y, w, h; /* pixels, y down, (0, 0) top-left of the window */
};

struct rtp_gui_layout {
    int win_w, win_h;
    float scale; /* 2 for windows 1000 pixels or more on both sides, else 1:
                    widgets, text and lines grow with it */
    struct rtp_gui_rect slider[RTP_GUI_NSLIDERS]; /* tracks, ISO first */
    struct rtp_gui_rect nav;                      /* upper right square */
    struct rtp_gui_rect info;                     /* lower left text: RTP_GUI_INFO_LINES
                                                     lines, drawn from the bottom up */
};

/* Lays the widgets out for a window of w x h pixels. */
void rtp_gui_layout_compute(struct rtp_gui_layout *l, int w, int h);
/* Index into layout.slider for a slider widget; -1 otherwise. */
int rtp_gui_slider_index(enum rtp_gui_widget w);
/* Which slider widget (or RTP_GUI_W_NAV's rectangle) contains (x, y);
 * RTP_GUI_W_NONE when none does or the GUI is hidden. A slider grabs a
 * few pixels above and below its track. */
enum rtp_gui_widget rtp_gui_hit(const struct rtp_gui_layout *l, bool visible, float x, float y);
/* Slider value for mouse x over a track spanning [lo, hi], clamped. */
double rtp_gui_slider_value(const struct rtp_gui_rect *track, double lo, double hi, float x);
/* Pixel x of the knob for value. */
float rtp_gui_slider_pos(const struct rtp_gui_rect *track, double lo, double hi, double value);

/* ---- navigator ---------------------------------------------------------- */

/* The navigator draws the whole volume's box (world extents) orthographically
 * with the main camera's rotation, scaled into layout.nav; the region's blue
 * box; and three axes from the region's centre along +X, +Y, +Z. */
struct rtp_gui_nav {
    float corner[8][2];  /* whole volume's box, pixels; bit i of the index
                            picks the high face on axis i */
    float rcorner[8][2]; /* the region's box */
    float axis0[2];      /* the axes' common start: the region centre */
    float axis1[3][2];   /* their ends */
    float axis_world[3]; /* each axis's length, world units */
    float scale;         /* pixels per world unit */
};

/* Projects the volume (sizes, spacing) and region (origin, size, voxels)
 * into rect with the camera's right/up vectors. */
void rtp_gui_nav_compute(struct rtp_gui_nav *n, const struct rtp_gui_rect *rect,
                         const float right[3], const float up[3], const uint32_t sizes[3],
                         const float spacing[3], const uint32_t origin[3], const uint32_t size[3]);
/* The axis (0, 1, 2) within tol pixels of (x, y), nearest first; -1 for
 * none. */
int rtp_gui_nav_hit(const struct rtp_gui_nav *n, float x, float y, float tol);
/* New region origin along `axis` after dragging by (dx, dy) pixels from a
 * drag that started with origin0: the mouse motion projected on the axis's
 * screen direction, in voxels, rounded, clamped to [0, sizes - size]. An
 * axis seen end-on (shorter than 4 pixels) does not move. */
uint32_t rtp_gui_nav_drag(const struct rtp_gui_nav *n, int axis, float dx, float dy,
                          uint32_t origin0, uint32_t size, uint32_t whole, float spacing);

/* Keeps a region inside the volume: size in [1, whole], origin in
 * [0, whole - size]. */
void rtp_gui_region_clamp(uint32_t origin[3], uint32_t size[3], const uint32_t whole[3]);
/* Changes size[axis] to new_size keeping the region's centre where it can. */
void rtp_gui_region_resize(uint32_t origin[3], uint32_t size[3], const uint32_t whole[3], int axis,
                           uint32_t new_size);

/* ---- surfaces ------------------------------------------------------------ */

/* The isosurfaces a FRAME_REQ carries (1..RTP_SURF_MAX, proto/proto.h) and
 * the one the iso and opacity sliders, the arrows and the colour key move. */
struct rtp_gui_surfs {
    uint32_t n;   /* 1..RTP_SURF_MAX */
    uint32_t sel; /* 0..n-1 */
    struct rtp_surface s[RTP_SURF_MAX];
};

/* Takes n surfaces (0 means 1, more than RTP_SURF_MAX are cut); a
 * non-finite isovalue becomes the middle of [lo, hi]; surface 0 selected. */
void rtp_gui_surfs_init(struct rtp_gui_surfs *s, const struct rtp_surface *surf, uint32_t n,
                        double lo, double hi);
/* Adds a surface and selects it: its isovalue the middle of the widest gap
 * between the isovalues present and the ends lo, hi; proto's default
 * opacity for its place (rtp_surf_default_opacity: 0.3 for all but the
 * first); the first palette colour no surface has. Returns
 * its index, or -1 (nothing changed) when RTP_SURF_MAX are there. */
int rtp_gui_surfs_add(struct rtp_gui_surfs *s, double lo, double hi);
/* Removes the selected surface and selects the one before it (or the new
 * first). The last surface stays: returns false then, true otherwise. */
bool rtp_gui_surfs_remove(struct rtp_gui_surfs *s);
/* Selects the surface `step` places on, wrapping (step may be negative). */
void rtp_gui_surfs_select(struct rtp_gui_surfs *s, int step);
/* Gives the selected surface the palette colour `step` places on from its
 * own (rtp_surf_palette, wrapping); a colour not in the palette (given on
 * the command line) goes to the first entry (step > 0) or the last. */
void rtp_gui_surfs_color(struct rtp_gui_surfs *s, int step);
/* Sets the selected surface's isovalue, clamped to [lo, hi]; true when it
 * changed. */
bool rtp_gui_surfs_set_iso(struct rtp_gui_surfs *s, double iso, double lo, double hi);
/* Sets the selected surface's opacity, clamped to [0, 1]; true when it
 * changed. */
bool rtp_gui_surfs_set_opacity(struct rtp_gui_surfs *s, double opacity);
/* The surface whose knob on the iso track (values lo..hi) is nearest to
 * mouse x, within tol pixels; the selected one wins a tie. -1 for none. */
int rtp_gui_surfs_pick(const struct rtp_gui_surfs *s, const struct rtp_gui_rect *track, double lo,
                       double hi, float x, float tol);
/* rgb in [0, 1] as six lower-case hex digits and a NUL (rtp-snap's
 * --color form). */
void rtp_gui_surf_hex(const float rgb[3], char out[7]);

/* Preview size for a w x h image: w/div, h/div, at least 16 (or the full
 * size when smaller). */
void rtp_gui_lowres_size(uint32_t w, uint32_t h, uint32_t div, uint32_t *lw, uint32_t *lh);
/* Letterbox: the largest rectangle of aspect fw:fh centred in ww x wh. */
struct rtp_gui_rect rtp_gui_letterbox(uint32_t fw, uint32_t fh, int ww, int wh);

#endif
