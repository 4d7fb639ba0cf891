/* raycaster/footprint: the screen rectangle a brick's owned box projects to
 * (object space renders only it), from the camera of docs/CONVENTIONS.md;
 * pure geometry, no GL, so test tools can cut their expectations to it. */
#include <assert.h>
#include <math.h>

#include "raycaster/raycaster.h"

/* pixels added on every side of the projected rectangle: a ray through a
 * pixel centre whose float sample lands a hair inside the box */
#define FOOT_MARGIN_PX 1.0
/* the box is widened by this fraction of the eye's distance to it (float
 * rounding of the shader's samples, ~1e-7 of that distance) */
#define FOOT_PAD_REL 1e-4

static double dot3(const double a[3], const double b[3])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

static bool unit3(double v[3])
{
    double l = sqrt(dot3(v, v));
    if (!(l > 0.0) || !isfinite(l))
        return false;
    for (int i = 0; i < 3; i++)
        v[i] /= l;
    return true;
}

enum rtp_rc_foot rtp_rc_footprint(const struct rtp_frame_req *req, const double lo[3],
                                  const double hi[3], uint32_t rect[4])
{
    double f[3], up[3], r[3], u[3], eye[3], far2 = 0.0;
    assert(req && lo && hi && rect);
    rect[0] = rect[1] = 0;
    rect[2] = req->width;
    rect[3] = req->height;
    for (int i = 0; i < 3; i++) {
        eye[i] = req->eye[i];
        f[i] = (double)req->center[i] - req->eye[i];
        up[i] = req->up[i];
    }
    r[0] = f[1] * up[2] - f[2] * up[1];
    r[1] = f[2] * up[0] - f[0] * up[2];
    r[2] = f[0] * up[1] - f[1] * up[0];
    if (!unit3(f) || !unit3(r))
        return RTP_RC_FOOT_ALL; /* rtp_msg_validate refuses such a camera */
    u[0] = r[1] * f[2] - r[2] * f[1];
    u[1] = r[2] * f[0] - r[0] * f[2];
    u[2] = r[0] * f[1] - r[1] * f[0];
    for (int i = 0; i < 3; i++) {
        double g = fmax(fabs(lo[i] - eye[i]), fabs(hi[i] - eye[i]));
        far2 += g * g;
    }
    double pad = FOOT_PAD_REL * sqrt(far2);
    double a = tan(req->fov_deg * M_PI / 360.0), aspect = (double)req->width / req->height;
    double zmin = INFINITY, zmax = -INFINITY;
    double xmin = INFINITY, xmax = -INFINITY, ymin = INFINITY, ymax = -INFINITY;
    for (int c = 0; c < 8; c++) {
        double q[3];
        for (int i = 0; i < 3; i++)
            q[i] = ((c >> i & 1) ? hi[i] + pad : lo[i] - pad) - eye[i];
        double z = dot3(q, f);
        zmin = fmin(zmin, z);
        zmax = fmax(zmax, z);
        if (!(z > 0.0))
            continue;
        /* docs/CONVENTIONS.md: d ~ f + X ra + Y ua with X = 2(px+0.5)/W - 1,
         * Y = 1 - 2(py+0.5)/H: the pixel-centre coordinates of the corner */
        double X = dot3(q, r) / (z * aspect * a), Y = dot3(q, u) / (z * a);
        double px = 0.5 * (X + 1.0) * req->width, py = 0.5 * (1.0 - Y) * req->height;
        xmin = fmin(xmin, px);
        xmax = fmax(xmax, px);
        ymin = fmin(ymin, py);
        ymax = fmax(ymax, py);
    }
    /* every ray point at t > 0 has (p - eye).f > 0 */
    if (zmax <= 0.0)
        goto out_none;
    /* the eye inside the box, or the box across the eye's plane: the
     * projection of its corners does not bound it */
    if (zmin <= 1e-3 * sqrt(far2))
        return RTP_RC_FOOT_ALL;
    /* pixel p's centre is at p + 0.5: the pixels whose centres can lie in
     * [xmin, xmax], widened by the margin */
    double x0 = floor(xmin - 0.5 - FOOT_MARGIN_PX), x1 = ceil(xmax - 0.5 + FOOT_MARGIN_PX);
    double y0 = floor(ymin - 0.5 - FOOT_MARGIN_PX), y1 = ceil(ymax - 0.5 + FOOT_MARGIN_PX);
    x0 = fmax(x0, 0.0);
    y0 = fmax(y0, 0.0);
    x1 = fmin(x1, (double)req->width - 1.0);
    y1 = fmin(y1, (double)req->height - 1.0);
    if (!(x0 <= x1 && y0 <= y1))
        goto out_none;
    rect[0] = (uint32_t)x0;
    rect[1] = (uint32_t)y0;
    rect[2] = (uint32_t)(x1 - x0) + 1;
    rect[3] = (uint32_t)(y1 - y0) + 1;
    return rect[2] == req->width && rect[3] == req->height ? RTP_RC_FOOT_ALL : RTP_RC_FOOT_SOME;
out_none:
    rect[0] = rect[1] = rect[2] = rect[3] = 0;
    return RTP_RC_FOOT_NONE;
}
