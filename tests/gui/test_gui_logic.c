/* tests/gui/test_gui_logic: rtp-viewer's pure GUI logic without a window:
 * orbit camera, layout and hit testing, sliders, navigator projection and
 * drag, region clamping, preview sizes and letterboxing, the surfaces. */
#include <math.h>
#include <string.h>

#include "tests/tap.h"
#include "viewer/gui.h"

static float len3(const float v[3])
{
    return sqrtf(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
}

static float dot3(const float a[3], const float b[3])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

static void test_camera(void)
{
    struct rtp_gui_cam c;
    float m[3] = {32, 32, 32}, eye[3], ctr[3], up[3], d[3], r[3], u[3];
    rtp_gui_cam_reset(&c, 55.4f, 30.0f);
    rtp_gui_cam_pose(&c, m, eye, ctr, up);
    for (int i = 0; i < 3; i++)
        d[i] = eye[i] - ctr[i];
    tap_ok(fabsf(len3(d) - c.dist) < 1e-3f && c.dist > 55.4f * 2.0f,
           "camera: eye at distance %.2f frames the sphere", c.dist);
    tap_ok(ctr[0] == m[0] && ctr[1] == m[1] && ctr[2] == m[2],
           "camera: looks at the region centre");
    tap_ok(fabsf(len3(up) - 1.0f) < 1e-5f && fabsf(dot3(up, d)) < 1e-3f,
           "camera: up is unit and orthogonal to the view");
    tap_ok(up[2] > 0.5f, "camera: +Z is up by default");

    float yaw0 = c.yaw, pitch0 = c.pitch, e0[3];
    memcpy(e0, eye, sizeof e0);
    rtp_gui_cam_rotate(&c, 64.0f, 0.0f, 256);
    tap_ok(fabsf(c.yaw - (yaw0 - 3.14159265f / 4.0f)) < 1e-4f && c.pitch == pitch0,
           "rotate: dragging right a quarter height turns yaw by -45 deg");
    rtp_gui_cam_pose(&c, m, eye, ctr, up);
    for (int i = 0; i < 3; i++)
        d[i] = eye[i] - ctr[i];
    tap_ok(fabsf(len3(d) - c.dist) < 1e-3f && fabsf(eye[2] - e0[2]) < 1e-3f,
           "rotate: horizontal drag keeps the distance and the height");
    rtp_gui_cam_rotate(&c, 0.0f, 128.0f, 256);
    tap_ok(fabsf(c.pitch - (pitch0 + 3.14159265f / 2.0f)) < 1e-4f,
           "rotate: dragging down half the height raises pitch by 90 deg");

    float dist0 = c.dist;
    rtp_gui_cam_zoom(&c, 1.0f, 1.0f, 1e6f);
    tap_ok(fabsf(c.dist - 0.9f * dist0) < 1e-3f, "zoom: one click is x0.9");
    rtp_gui_cam_zoom(&c, -1000.0f, 1.0f, 500.0f);
    tap_ok(c.dist == 500.0f, "zoom: clamped to the maximum distance");

    rtp_gui_cam_reset(&c, 10.0f, 30.0f);
    rtp_gui_cam_basis(&c, r, u);
    rtp_gui_cam_pan(&c, 10.0f, 0.0f, 100);
    float px = 2.0f * c.dist * tanf(15.0f * 3.14159265f / 180.0f) / 100.0f;
    tap_ok(fabsf(dot3(c.pan, r) + 10.0f * px) < 1e-3f && fabsf(dot3(c.pan, u)) < 1e-4f,
           "pan: dragging right moves the target left by the pixel size");
}

static void test_layout(void)
{
    struct rtp_gui_layout l;
    rtp_gui_layout_compute(&l, 256, 256);
    const struct rtp_gui_rect *iso = &l.slider[0];
    tap_ok(iso->x >= 0 && iso->x + iso->w < l.nav.x, "layout: sliders left of the navigator");
    tap_ok(l.nav.x + l.nav.w <= 256 && l.nav.y < 20, "layout: navigator at the upper right");
    tap_ok(l.info.y > l.slider[5].y + 20 && l.info.y + l.info.h <= 256,
           "layout: information at the lower left");
    float cx = iso->x + iso->w / 2, cy = iso->y + iso->h / 2;
    tap_ok(rtp_gui_hit(&l, true, cx, cy) == RTP_GUI_W_ISO, "hit: iso slider");
    tap_ok(rtp_gui_hit(&l, true, cx, l.slider[5].y + 4) == RTP_GUI_W_NTH,
           "hit: intersection slider");
    tap_ok(rtp_gui_hit(&l, true, cx, l.slider[3].y + 4) == RTP_GUI_W_SIZE_Y, "hit: Y size slider");
    tap_ok(rtp_gui_hit(&l, true, cx, l.slider[1].y + 4) == RTP_GUI_W_OPACITY,
           "hit: opacity slider, right under the iso slider");
    tap_ok(rtp_gui_hit(&l, false, cx, cy) == RTP_GUI_W_NONE,
           "hit: nothing while the GUI is hidden");
    tap_ok(rtp_gui_hit(&l, true, 128, 150) == RTP_GUI_W_NONE, "hit: the picture is no widget");
    tap_ok(rtp_gui_hit(&l, true, l.nav.x + 5, l.nav.y + 5) == RTP_GUI_W_NAV, "hit: navigator");
    tap_ok(rtp_gui_slider_index(RTP_GUI_W_SIZE_Z) == 4 &&
               rtp_gui_slider_index(RTP_GUI_W_OPACITY) == 1 &&
               rtp_gui_slider_index(RTP_GUI_W_NAV) == -1,
           "slider index");
    double v = rtp_gui_slider_value(iso, 0, 1000, iso->x + iso->w * 0.25f);
    tap_ok(fabs(v - 250.0) < 1e-3, "slider: a quarter along is 250 of 0..1000");
    tap_ok(rtp_gui_slider_value(iso, 0, 1000, -50) == 0 &&
               rtp_gui_slider_value(iso, 0, 1000, 1e4f) == 1000,
           "slider: clamped at both ends");
    tap_ok(fabsf(rtp_gui_slider_pos(iso, 0, 1000, 250) - (iso->x + iso->w * 0.25f)) < 1e-3f,
           "slider: knob position inverts the value");
    tap_ok(l.scale == 1.0f, "layout: scale 1 in a small window");
    struct rtp_gui_layout big;
    rtp_gui_layout_compute(&big, 1600, 1200);
    tap_ok(big.scale == 2.0f && big.slider[0].h == 2 * l.slider[0].h &&
               big.slider[1].y == 2 * l.slider[1].y,
           "layout: widgets double in a 1600x1200 window");
    tap_ok(rtp_gui_hit(&big, true, big.slider[5].x + 10, big.slider[5].y + 12) == RTP_GUI_W_NTH,
           "hit: follows the scaled layout");
    rtp_gui_layout_compute(&l, 96, 64);
    tap_ok(l.nav.x >= 0 && l.info.y >= 0, "layout: a tiny window stays on screen");
}

static void test_nav(void)
{
    struct rtp_gui_layout l;
    struct rtp_gui_cam c;
    struct rtp_gui_nav n;
    float r[3], u[3];
    uint32_t sizes[3] = {64, 64, 64}, org[3] = {16, 16, 16}, sz[3] = {32, 32, 32};
    float sp[3] = {1, 1, 1};
    rtp_gui_layout_compute(&l, 256, 256);
    rtp_gui_cam_reset(&c, 30, 30);
    rtp_gui_cam_basis(&c, r, u);
    rtp_gui_nav_compute(&n, &l.nav, r, u, sizes, sp, org, sz);
    bool inside = true;
    for (int k = 0; k < 8; k++)
        inside = inside && n.corner[k][0] >= l.nav.x && n.corner[k][0] <= l.nav.x + l.nav.w &&
                 n.corner[k][1] >= l.nav.y && n.corner[k][1] <= l.nav.y + l.nav.h;
    tap_ok(inside, "nav: the whole box fits the navigator");
    tap_ok(fabsf(n.axis0[0] - (l.nav.x + l.nav.w / 2)) < 1e-3f,
           "nav: a centred region projects to the centre");
    /* +Z points up on screen */
    tap_ok(n.axis1[2][1] < n.axis0[1] - 10, "nav: the Z axis points up");
    for (int a = 0; a < 3; a++) {
        float hx = n.axis0[0] + 0.8f * (n.axis1[a][0] - n.axis0[0]);
        float hy = n.axis0[1] + 0.8f * (n.axis1[a][1] - n.axis0[1]);
        tap_ok(rtp_gui_nav_hit(&n, hx, hy, 4) == a, "nav: hit axis %d", a);
    }
    tap_ok(rtp_gui_nav_hit(&n, l.nav.x + 1, l.nav.y + l.nav.h - 1, 4) == -1,
           "nav: a corner hits no axis");
    float vx = n.axis1[0][0] - n.axis0[0], vy = n.axis1[0][1] - n.axis0[1];
    float f = 8.0f / n.axis_world[0]; /* 8 voxels along x */
    uint32_t o = rtp_gui_nav_drag(&n, 0, vx * f, vy * f, 16, 32, 64, 1.0f);
    tap_ok(o == 24, "nav: dragging along X by 8 voxels moves origin 16 -> %u", o);
    o = rtp_gui_nav_drag(&n, 0, -vx * 10, -vy * 10, 16, 32, 64, 1.0f);
    tap_ok(o == 0, "nav: clamped at the volume's low face");
    o = rtp_gui_nav_drag(&n, 0, vx * 10, vy * 10, 16, 32, 64, 1.0f);
    tap_ok(o == 32, "nav: clamped at the high face (64 - 32)");
    o = rtp_gui_nav_drag(&n, 0, -vy * f, vx * f, 16, 32, 64, 1.0f);
    tap_ok(o == 16, "nav: motion across the axis does not move");
    o = rtp_gui_nav_drag(&n, 1, 50, 50, 0, 64, 64, 1.0f);
    tap_ok(o == 0, "nav: a region as big as the volume stays at 0");
}

static void test_region(void)
{
    uint32_t whole[3] = {64, 48, 40}, o[3] = {60, 0, 10}, s[3] = {10, 0, 100};
    rtp_gui_region_clamp(o, s, whole);
    tap_ok(o[0] == 54 && s[0] == 10 && s[1] == 1 && s[2] == 40 && o[2] == 0,
           "region: clamped into the volume");
    uint32_t o2[3] = {16, 0, 0}, s2[3] = {32, 48, 40};
    rtp_gui_region_resize(o2, s2, whole, 0, 16);
    tap_ok(o2[0] == 24 && s2[0] == 16, "region: shrinking keeps the centre");
    rtp_gui_region_resize(o2, s2, whole, 0, 1000);
    tap_ok(o2[0] == 0 && s2[0] == 64, "region: growing clamps to the volume");
    uint32_t lw, lh;
    rtp_gui_lowres_size(512, 256, 4, &lw, &lh);
    tap_ok(lw == 128 && lh == 64, "lowres: a quarter size");
    rtp_gui_lowres_size(40, 8, 4, &lw, &lh);
    tap_ok(lw == 16 && lh == 8, "lowres: at least 16 unless smaller");
    struct rtp_gui_rect b = rtp_gui_letterbox(100, 50, 200, 200);
    tap_ok(b.x == 0 && b.w == 200 && b.h == 100 && b.y == 50,
           "letterbox: a wide frame in a square window");
}

static bool rgb_is(const float rgb[3], int pal)
{
    return memcmp(rgb, rtp_surf_palette[pal], 3 * sizeof rgb[0]) == 0;
}

static void test_surfaces(void)
{
    struct rtp_gui_surfs s;
    struct rtp_surface one = {NAN, {0.9f, 0.8f, 0.7f}, 1.0f};
    rtp_gui_surfs_init(&s, &one, 0, 0.0, 200.0);
    tap_ok(s.n == 1 && s.sel == 0 && s.s[0].iso == 100.0f && s.s[0].opacity == 1.0f,
           "surfaces: nsurf 0 means one; a NaN isovalue is the middle of the range");

    one.iso = 150.0f;
    rtp_gui_surfs_init(&s, &one, 1, 0.0, 200.0);
    int k = rtp_gui_surfs_add(&s, 0.0, 200.0);
    tap_ok(k == 1 && s.n == 2 && s.sel == 1, "add: the new surface is selected (%d of %u)", k, s.n);
    tap_ok(s.s[1].iso == 75.0f, "add: in the middle of the widest gap, 0..150 -> %.1f",
           (double)s.s[1].iso);
    tap_ok(s.s[1].opacity == 0.3f && s.s[0].opacity == 1.0f, "add: opacity 0.3, the first keeps 1");
    tap_ok(rgb_is(s.s[0].rgb, 0) && rgb_is(s.s[1].rgb, 1),
           "add: the first palette colour no surface has");
    rtp_gui_surfs_add(&s, 0.0, 200.0);
    rtp_gui_surfs_add(&s, 0.0, 200.0);
    tap_ok(s.n == 4 && s.s[2].iso == 37.5f && s.s[3].iso == 112.5f,
           "add: the widest gap, the lowest of equal ones (37.5, then 112.5)");
    bool distinct = true;
    for (int i = 0; i < 4; i++)
        for (int j = 0; j < i; j++)
            distinct = distinct && memcmp(s.s[i].rgb, s.s[j].rgb, sizeof s.s[i].rgb) != 0;
    tap_ok(distinct, "add: four surfaces, four palette colours");
    struct rtp_gui_surfs before = s;
    tap_ok(rtp_gui_surfs_add(&s, 0.0, 200.0) == -1 && memcmp(&s, &before, sizeof s) == 0,
           "add: a fifth is refused and changes nothing");

    s.sel = 1;
    tap_ok(rtp_gui_surfs_remove(&s) && s.n == 3 && s.sel == 0 && s.s[0].iso == 150.0f &&
               s.s[1].iso == 37.5f && s.s[2].iso == 112.5f,
           "remove: the selected one goes, the rest keep their order, the one before is selected");
    rtp_gui_surfs_remove(&s);
    tap_ok(s.n == 2 && s.sel == 0 && s.s[0].iso == 37.5f,
           "remove: the first, the new first selected");
    rtp_gui_surfs_remove(&s);
    tap_ok(s.n == 1 && !rtp_gui_surfs_remove(&s) && s.n == 1 && s.s[0].iso == 112.5f,
           "remove: the last surface stays");
    int c = rtp_gui_surfs_add(&s, 0.0, 200.0);
    tap_ok(c == 1 && s.s[1].iso == 56.25f && rgb_is(s.s[1].rgb, 0),
           "add after removals: the widest gap (0..112.5), the colour freed (%.2f)",
           (double)s.s[1].iso);

    rtp_gui_surfs_add(&s, 0.0, 200.0);
    s.sel = 0;
    rtp_gui_surfs_select(&s, 1);
    tap_ok(s.sel == 1, "select: next");
    rtp_gui_surfs_select(&s, 2);
    tap_ok(s.sel == 0, "select: wraps past the last");
    rtp_gui_surfs_select(&s, -1);
    tap_ok(s.sel == 2, "select: previous wraps to the last");

    memcpy(s.s[2].rgb, rtp_surf_palette[2], sizeof s.s[2].rgb);
    rtp_gui_surfs_color(&s, 1);
    tap_ok(rgb_is(s.s[2].rgb, 3), "colour: next palette entry");
    rtp_gui_surfs_color(&s, 1);
    tap_ok(rgb_is(s.s[2].rgb, 0), "colour: wraps to the first");
    rtp_gui_surfs_color(&s, -1);
    tap_ok(rgb_is(s.s[2].rgb, 3), "colour: previous wraps to the last");
    s.s[2].rgb[0] = 0.123f;
    rtp_gui_surfs_color(&s, 1);
    tap_ok(rgb_is(s.s[2].rgb, 0), "colour: one not in the palette goes to its first");

    tap_ok(rtp_gui_surfs_set_opacity(&s, 1.5) && s.s[2].opacity == 1.0f, "opacity: clamped to 1");
    tap_ok(rtp_gui_surfs_set_opacity(&s, -0.5) && s.s[2].opacity == 0.0f &&
               !rtp_gui_surfs_set_opacity(&s, 0.0),
           "opacity: clamped to 0; no change is no change");
    tap_ok(s.s[0].opacity == 0.3f && s.s[1].opacity == 0.3f,
           "opacity: only the selected surface's");
    tap_ok(rtp_gui_surfs_set_iso(&s, 500.0, 0.0, 200.0) && s.s[2].iso == 200.0f &&
               !rtp_gui_surfs_set_iso(&s, 300.0, 0.0, 200.0),
           "iso: clamped to the range; no change is no change");

    struct rtp_gui_rect t = {10.0f, 0.0f, 200.0f, 8.0f};
    s.n = 3;
    s.s[0].iso = 50.0f;  /* x 60 */
    s.s[1].iso = 150.0f; /* x 160 */
    s.s[2].iso = 154.0f; /* x 164 */
    s.sel = 0;
    tap_ok(rtp_gui_surfs_pick(&s, &t, 0, 200, 57.0f, 6.0f) == 0, "pick: the knob under the mouse");
    tap_ok(rtp_gui_surfs_pick(&s, &t, 0, 200, 163.0f, 6.0f) == 2, "pick: the nearest knob");
    tap_ok(rtp_gui_surfs_pick(&s, &t, 0, 200, 100.0f, 6.0f) == -1, "pick: none far from knobs");
    s.s[2].iso = 150.0f;
    s.sel = 2;
    tap_ok(rtp_gui_surfs_pick(&s, &t, 0, 200, 161.0f, 6.0f) == 2,
           "pick: knobs on top of each other give the selected one");

    char hex[7];
    float rgb[3] = {0.9f, 0.8f, 0.7f};
    rtp_gui_surf_hex(rgb, hex);
    tap_ok(strcmp(hex, "e6ccb3") == 0, "hex: 0.9 0.8 0.7 is e6ccb3 (%s)", hex);
    float odd[3] = {-1.0f, 2.0f, 0.5f};
    rtp_gui_surf_hex(odd, hex);
    tap_ok(strcmp(hex, "00ff80") == 0, "hex: clamped to [0, 1] (%s)", hex);
}

int main(void)
{
    test_camera();
    test_layout();
    test_nav();
    test_region();
    test_surfaces();
    return tap_done();
}
