/* viewer/gui_logic: rtp-viewer's pure GUI logic: orbit camera, widget
 * layout and hit testing, slider values, the navigator's projection and
 * drag, region clamping, the list of isosurfaces. No GLFW, no GL:
 * tests/gui/test_gui_logic.c. */
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "viewer/gui.h"

#define PI_F 3.14159265358979f

static float clampf(float v, float lo, float hi)
{
    return v < lo ? lo : v > hi ? hi : v;
}

void rtp_gui_cam_reset(struct rtp_gui_cam *c, float radius, float fov_deg)
{
    if (!(fov_deg > 1.0f && fov_deg < 170.0f))
        fov_deg = 30.0f;
    if (!(radius > 0.0f))
        radius = 1.0f;
    c->yaw = 30.0f * PI_F / 180.0f;
    c->pitch = 20.0f * PI_F / 180.0f;
    c->fov_deg = fov_deg;
    c->dist = radius / (0.8f * tanf(fov_deg * PI_F / 360.0f));
    c->pan[0] = c->pan[1] = c->pan[2] = 0.0f;
}

/* Unit vector from the target to the eye; its derivative in pitch is up. */
static void cam_dir(const struct rtp_gui_cam *c, float e[3], float up[3])
{
    float cy = cosf(c->yaw), sy = sinf(c->yaw);
    float cp = cosf(c->pitch), sp = sinf(c->pitch);
    e[0] = sy * cp;
    e[1] = -cy * cp;
    e[2] = sp;
    up[0] = -sy * sp;
    up[1] = cy * sp;
    up[2] = cp;
}

void rtp_gui_cam_basis(const struct rtp_gui_cam *c, float right[3], float up[3])
{
    float e[3];
    cam_dir(c, e, up);
    /* r = f x up with f = -e */
    right[0] = -(e[1] * up[2] - e[2] * up[1]);
    right[1] = -(e[2] * up[0] - e[0] * up[2]);
    right[2] = -(e[0] * up[1] - e[1] * up[0]);
}

void rtp_gui_cam_pose(const struct rtp_gui_cam *c, const float m[3], float eye[3], float center[3],
                      float up[3])
{
    float e[3];
    cam_dir(c, e, up);
    for (int i = 0; i < 3; i++) {
        center[i] = m[i] + c->pan[i];
        eye[i] = center[i] + c->dist * e[i];
    }
}

void rtp_gui_cam_rotate(struct rtp_gui_cam *c, float dx, float dy, int win_h)
{
    float k = (PI_F / 2.0f) / (0.5f * (float)(win_h > 1 ? win_h : 1));
    c->yaw -= dx * k;
    c->pitch += dy * k;
    /* keep the angles small so float precision stays put over long use */
    c->yaw = remainderf(c->yaw, 2.0f * PI_F);
    c->pitch = remainderf(c->pitch, 2.0f * PI_F);
}

void rtp_gui_cam_zoom(struct rtp_gui_cam *c, float clicks, float min_dist, float max_dist)
{
    c->dist = clampf(c->dist * powf(0.9f, clicks), min_dist, max_dist);
}

void rtp_gui_cam_pan(struct rtp_gui_cam *c, float dx, float dy, int win_h)
{
    float r[3], u[3];
    float px = 2.0f * c->dist * tanf(c->fov_deg * PI_F / 360.0f) / (float)(win_h > 1 ? win_h : 1);
    rtp_gui_cam_basis(c, r, u);
    for (int i = 0; i < 3; i++)
        c->pan[i] += (-dx * r[i] + dy * u[i]) * px;
}

/* ---- widgets ------------------------------------------------------------ */

void rtp_gui_layout_compute(struct rtp_gui_layout *l, int w, int h)
{
    float fw = (float)w, fh = (float)h;
    float k = (w < h ? w : h) >= 1000 ? 2.0f : 1.0f;
    float tw = clampf(fw * 0.35f, 50.0f * k, 220.0f * k);
    float side = clampf((fw < fh ? fw : fh) * 0.3f, 48.0f * k, 180.0f * k);
    l->win_w = w;
    l->win_h = h;
    l->scale = k;
    for (int i = 0; i < RTP_GUI_NSLIDERS; i++) {
        l->slider[i].x = 8.0f * k;
        l->slider[i].y = (8.0f + 16.0f * (float)i) * k;
        l->slider[i].w = tw;
        l->slider[i].h = 8.0f * k;
    }
    l->nav.w = l->nav.h = side;
    l->nav.x = fw - side - 8.0f * k;
    l->nav.y = 8.0f * k;
    l->info.x = 8.0f * k;
    l->info.h = 10.0f * (float)RTP_GUI_INFO_LINES * k;
    l->info.y = clampf(fh - l->info.h - 4.0f * k, 0.0f, fh);
    l->info.w = clampf(fw - 16.0f * k, 0.0f, 260.0f * k);
}

int rtp_gui_slider_index(enum rtp_gui_widget w)
{
    if (w >= RTP_GUI_W_ISO && w <= RTP_GUI_W_NTH)
        return (int)w - (int)RTP_GUI_W_ISO;
    return -1;
}

static bool in_rect(const struct rtp_gui_rect *r, float x, float y, float grow)
{
    return x >= r->x - grow && x < r->x + r->w + grow && y >= r->y - grow && y < r->y + r->h + grow;
}

enum rtp_gui_widget rtp_gui_hit(const struct rtp_gui_layout *l, bool visible, float x, float y)
{
    if (!visible)
        return RTP_GUI_W_NONE;
    for (int i = 0; i < RTP_GUI_NSLIDERS; i++)
        if (in_rect(&l->slider[i], x, y, 3.0f * l->scale))
            return (enum rtp_gui_widget)(RTP_GUI_W_ISO + i);
    if (in_rect(&l->nav, x, y, 0.0f))
        return RTP_GUI_W_NAV;
    return RTP_GUI_W_NONE;
}

double rtp_gui_slider_value(const struct rtp_gui_rect *track, double lo, double hi, float x)
{
    double t = track->w > 0.0f ? (double)(x - track->x) / track->w : 0.0;
    t = t < 0.0 ? 0.0 : t > 1.0 ? 1.0 : t;
    return lo + t * (hi - lo);
}

float rtp_gui_slider_pos(const struct rtp_gui_rect *track, double lo, double hi, double value)
{
    double t = hi > lo ? (value - lo) / (hi - lo) : 0.0;
    t = t < 0.0 ? 0.0 : t > 1.0 ? 1.0 : t;
    return track->x + (float)(t * track->w);
}

/* ---- navigator ---------------------------------------------------------- */

static void nav_point(const struct rtp_gui_nav *n, const float c[2], const float m[3],
                      const float right[3], const float up[3], const float p[3], float out[2])
{
    float d[3] = {p[0] - m[0], p[1] - m[1], p[2] - m[2]};
    out[0] = c[0] + n->scale * (d[0] * right[0] + d[1] * right[1] + d[2] * right[2]);
    out[1] = c[1] - n->scale * (d[0] * up[0] + d[1] * up[1] + d[2] * up[2]);
}

void rtp_gui_nav_compute(struct rtp_gui_nav *n, const struct rtp_gui_rect *rect,
                         const float right[3], const float up[3], const uint32_t sizes[3],
                         const float spacing[3], const uint32_t origin[3], const uint32_t size[3])
{
    float ext[3], m[3], lo[3], hi[3], rc[3];
    float c[2] = {rect->x + 0.5f * rect->w, rect->y + 0.5f * rect->h};
    float radius = 0.0f;
    for (int i = 0; i < 3; i++) {
        ext[i] = (float)sizes[i] * spacing[i];
        m[i] = 0.5f * ext[i];
        radius += 0.25f * ext[i] * ext[i];
        lo[i] = (float)origin[i] * spacing[i];
        hi[i] = (float)(origin[i] + size[i]) * spacing[i];
        rc[i] = 0.5f * (lo[i] + hi[i]);
    }
    radius = sqrtf(radius);
    n->scale = radius > 0.0f ? 0.45f * (rect->w < rect->h ? rect->w : rect->h) / radius : 1.0f;
    for (int k = 0; k < 8; k++) {
        float p[3], q[3];
        for (int i = 0; i < 3; i++) {
            p[i] = (k >> i) & 1 ? ext[i] : 0.0f;
            q[i] = (k >> i) & 1 ? hi[i] : lo[i];
        }
        nav_point(n, c, m, right, up, p, n->corner[k]);
        nav_point(n, c, m, right, up, q, n->rcorner[k]);
    }
    nav_point(n, c, m, right, up, rc, n->axis0);
    for (int a = 0; a < 3; a++) {
        float p[3] = {rc[0], rc[1], rc[2]};
        /* reaches past the blue box so it can be grabbed outside it */
        n->axis_world[a] = 0.5f * (hi[a] - lo[a]) + 0.35f * radius;
        p[a] += n->axis_world[a];
        nav_point(n, c, m, right, up, p, n->axis1[a]);
    }
}

static float seg_dist(const float a[2], const float b[2], float x, float y)
{
    float vx = b[0] - a[0], vy = b[1] - a[1];
    float wx = x - a[0], wy = y - a[1];
    float l2 = vx * vx + vy * vy;
    float t = l2 > 0.0f ? (wx * vx + wy * vy) / l2 : 0.0f;
    t = clampf(t, 0.0f, 1.0f);
    float ex = a[0] + t * vx - x, ey = a[1] + t * vy - y;
    return sqrtf(ex * ex + ey * ey);
}

int rtp_gui_nav_hit(const struct rtp_gui_nav *n, float x, float y, float tol)
{
    int best = -1;
    float bestd = tol;
    for (int a = 0; a < 3; a++) {
        float vx = n->axis1[a][0] - n->axis0[0];
        float vy = n->axis1[a][1] - n->axis0[1];
        if (vx * vx + vy * vy < 16.0f)
            continue;
        /* the outer part only: near the centre the three axes meet */
        float mid[2] = {n->axis0[0] + 0.3f * vx, n->axis0[1] + 0.3f * vy};
        float d = seg_dist(mid, n->axis1[a], x, y);
        if (d <= bestd) {
            bestd = d;
            best = a;
        }
    }
    return best;
}

uint32_t rtp_gui_nav_drag(const struct rtp_gui_nav *n, int axis, float dx, float dy,
                          uint32_t origin0, uint32_t size, uint32_t whole, float spacing)
{
    if (axis < 0 || axis > 2 || size >= whole || !(spacing > 0.0f))
        return size >= whole ? 0 : origin0;
    float vx = n->axis1[axis][0] - n->axis0[0];
    float vy = n->axis1[axis][1] - n->axis0[1];
    float l2 = vx * vx + vy * vy;
    if (l2 < 16.0f)
        return origin0;
    /* fraction of the axis's screen length, times its world length */
    float world = (dx * vx + dy * vy) / l2 * n->axis_world[axis];
    float o = (float)origin0 + world / spacing;
    float maxo = (float)(whole - size);
    return (uint32_t)lroundf(clampf(o, 0.0f, maxo));
}

void rtp_gui_region_clamp(uint32_t origin[3], uint32_t size[3], const uint32_t whole[3])
{
    for (int i = 0; i < 3; i++) {
        if (size[i] < 1)
            size[i] = 1;
        if (size[i] > whole[i])
            size[i] = whole[i];
        if (origin[i] > whole[i] - size[i])
            origin[i] = whole[i] - size[i];
    }
}

void rtp_gui_region_resize(uint32_t origin[3], uint32_t size[3], const uint32_t whole[3], int axis,
                           uint32_t new_size)
{
    if (axis < 0 || axis > 2)
        return;
    if (new_size < 1)
        new_size = 1;
    if (new_size > whole[axis])
        new_size = whole[axis];
    /* centre in doubled units to stay in integers */
    int64_t c2 = 2 * (int64_t)origin[axis] + size[axis];
    int64_t o = (c2 - (int64_t)new_size) / 2;
    if (o < 0)
        o = 0;
    if (o > (int64_t)whole[axis] - new_size)
        o = (int64_t)whole[axis] - new_size;
    origin[axis] = (uint32_t)o;
    size[axis] = new_size;
}

/* ---- surfaces ------------------------------------------------------------ */

void rtp_gui_surfs_init(struct rtp_gui_surfs *s, const struct rtp_surface *surf, uint32_t n,
                        double lo, double hi)
{
    memset(s, 0, sizeof *s);
    s->n = n < 1 ? 1 : n > RTP_SURF_MAX ? RTP_SURF_MAX : n;
    memcpy(s->s, surf, s->n * sizeof *surf);
    for (uint32_t i = 0; i < s->n; i++)
        if (!isfinite(s->s[i].iso))
            s->s[i].iso = (float)(0.5 * (lo + hi));
}

static bool same_rgb(const float a[3], const float b[3])
{
    return a[0] == b[0] && a[1] == b[1] && a[2] == b[2];
}

/* Index of rgb in the palette, -1 when it is none of its colours. */
static int palette_index(const float rgb[3])
{
    for (int i = 0; i < RTP_SURF_MAX; i++)
        if (same_rgb(rgb, rtp_surf_palette[i]))
            return i;
    return -1;
}

int rtp_gui_surfs_add(struct rtp_gui_surfs *s, double lo, double hi)
{
    double v[RTP_SURF_MAX + 2], best_lo = lo, best_w = -1.0;
    uint32_t nv = 0;
    if (s->n >= RTP_SURF_MAX)
        return -1;
    if (!(hi > lo))
        hi = lo + 1.0;
    v[nv++] = lo;
    v[nv++] = hi;
    for (uint32_t i = 0; i < s->n; i++)
        v[nv++] = s->s[i].iso < lo ? lo : s->s[i].iso > hi ? hi : (double)s->s[i].iso;
    for (uint32_t i = 1; i < nv; i++) /* insertion sort: at most 6 values */
        for (uint32_t j = i; j > 0 && v[j - 1] > v[j]; j--) {
            double t = v[j];
            v[j] = v[j - 1];
            v[j - 1] = t;
        }
    for (uint32_t i = 0; i + 1 < nv; i++)
        if (v[i + 1] - v[i] > best_w) {
            best_w = v[i + 1] - v[i];
            best_lo = v[i];
        }
    struct rtp_surface *n = &s->s[s->n];
    n->iso = (float)(best_lo + 0.5 * best_w);
    n->opacity = rtp_surf_default_opacity(s->n);
    int c = (int)s->n % RTP_SURF_MAX;
    for (int p = 0; p < RTP_SURF_MAX; p++) {
        bool used = false;
        for (uint32_t i = 0; i < s->n; i++)
            used = used || same_rgb(s->s[i].rgb, rtp_surf_palette[p]);
        if (!used) {
            c = p;
            break;
        }
    }
    memcpy(n->rgb, rtp_surf_palette[c], sizeof n->rgb);
    s->sel = s->n++;
    return (int)s->sel;
}

bool rtp_gui_surfs_remove(struct rtp_gui_surfs *s)
{
    if (s->n <= 1)
        return false;
    memmove(&s->s[s->sel], &s->s[s->sel + 1], (s->n - s->sel - 1) * sizeof s->s[0]);
    s->n--;
    memset(&s->s[s->n], 0, sizeof s->s[0]);
    if (s->sel > 0)
        s->sel--;
    return true;
}

void rtp_gui_surfs_select(struct rtp_gui_surfs *s, int step)
{
    int n = (int)s->n;
    s->sel = (uint32_t)((((int)s->sel + step) % n + n) % n);
}

void rtp_gui_surfs_color(struct rtp_gui_surfs *s, int step)
{
    float *rgb = s->s[s->sel].rgb;
    int i = palette_index(rgb), n = RTP_SURF_MAX;
    if (i < 0)
        i = step > 0 ? 0 : n - 1;
    else
        i = ((i + step) % n + n) % n;
    memcpy(rgb, rtp_surf_palette[i], 3 * sizeof *rgb);
}

bool rtp_gui_surfs_set_iso(struct rtp_gui_surfs *s, double iso, double lo, double hi)
{
    float v = (float)(iso < lo ? lo : iso > hi ? hi : iso);
    bool changed = v != s->s[s->sel].iso;
    s->s[s->sel].iso = v;
    return changed;
}

bool rtp_gui_surfs_set_opacity(struct rtp_gui_surfs *s, double opacity)
{
    float v = (float)(opacity < 0.0 ? 0.0 : opacity > 1.0 ? 1.0 : opacity);
    bool changed = v != s->s[s->sel].opacity;
    s->s[s->sel].opacity = v;
    return changed;
}

int rtp_gui_surfs_pick(const struct rtp_gui_surfs *s, const struct rtp_gui_rect *track, double lo,
                       double hi, float x, float tol)
{
    int best = -1;
    float bestd = tol;
    for (uint32_t i = 0; i < s->n; i++) {
        float d = fabsf(rtp_gui_slider_pos(track, lo, hi, s->s[i].iso) - x);
        if (d < bestd || (d <= bestd && (best < 0 || i == s->sel))) {
            bestd = d;
            best = (int)i;
        }
    }
    return best;
}

void rtp_gui_surf_hex(const float rgb[3], char out[7])
{
    unsigned c[3];
    for (int i = 0; i < 3; i++)
        c[i] = (unsigned)lroundf(clampf(rgb[i], 0.0f, 1.0f) * 255.0f);
    snprintf(out, 7, "%02x%02x%02x", c[0], c[1], c[2]);
}

void rtp_gui_lowres_size(uint32_t w, uint32_t h, uint32_t div, uint32_t *lw, uint32_t *lh)
{
    if (div < 1)
        div = 1;
    *lw = w / div;
    *lh = h / div;
    if (*lw < 16)
        *lw = w < 16 ? w : 16;
    if (*lh < 16)
        *lh = h < 16 ? h : 16;
    if (*lw < 1)
        *lw = 1;
    if (*lh < 1)
        *lh = 1;
}

struct rtp_gui_rect rtp_gui_letterbox(uint32_t fw, uint32_t fh, int ww, int wh)
{
    struct rtp_gui_rect r = {0.0f, 0.0f, (float)ww, (float)wh};
    if (fw == 0 || fh == 0 || ww <= 0 || wh <= 0)
        return r;
    float fa = (float)fw / (float)fh, wa = (float)ww / (float)wh;
    if (fa > wa) {
        r.h = (float)ww / fa;
        r.y = 0.5f * ((float)wh - r.h);
    } else {
        r.w = (float)wh * fa;
        r.x = 0.5f * ((float)ww - r.w);
    }
    return r;
}
