// Cubic B-spline reconstruction through trilinear fetches (Sigg & Hadwiger,
// GPU Gems 2 ch. 20; seed 2.1.4-2.1.5): value, gradient and Hessian from 8,
// 3x8 and 3x12+3x8 fetches. Positions q are voxel coordinates relative to the
// delivered box (texel j has its centre at j + 0.5).

uniform sampler3D u_vol;
uniform sampler3D u_voln; // the same brick through a nearest sampler
uniform vec3 u_inv_dsize; // 1 / delivered box size (voxels)

int rtp_nfetch = 0;

float rtp_tex(vec3 tc)
{
    rtp_nfetch++;
    return textureLod(u_vol, tc, 0.0).r;
}

// Plain trilinear interpolation.
float rtp_linear(vec3 q)
{
    return rtp_tex(q * u_inv_dsize);
}

// Per-axis fetch positions (texture coordinates) and weights of the two
// linear fetches that make one 4-tap kernel: value (B-spline weights) and
// first derivative (its derivative weights; they sum to zero).
void rtp_bs_value(vec3 i, vec3 t, out vec3 p0, out vec3 p1, out vec3 g0)
{
    vec3 t2 = t * t, t3 = t2 * t;
    vec3 w0 = (1.0 - 3.0 * t + 3.0 * t2 - t3) * (1.0 / 6.0);
    vec3 w1 = (4.0 - 6.0 * t2 + 3.0 * t3) * (1.0 / 6.0);
    vec3 w2 = (1.0 + 3.0 * t + 3.0 * t2 - 3.0 * t3) * (1.0 / 6.0);
    vec3 w3 = t3 * (1.0 / 6.0);
    g0 = w0 + w1;
    p0 = (i - 0.5 + w1 / g0) * u_inv_dsize;
    p1 = (i + 1.5 + w3 / (w2 + w3)) * u_inv_dsize;
}

void rtp_bs_deriv(vec3 i, vec3 t, out vec3 p0, out vec3 p1, out vec3 g0)
{
    vec3 t2 = t * t;
    vec3 w1 = 1.5 * t2 - 2.0 * t;      // w0' = -(1-t)^2/2
    vec3 w3 = 0.5 * t2;                // w2' = (1 + 2t - 3t^2)/2
    g0 = t2 - t - 0.5;                 // w0' + w1' = -(w2' + w3')
    p0 = (i - 0.5 + w1 / g0) * u_inv_dsize;
    p1 = (i + 1.5 + w3 / (-g0)) * u_inv_dsize;
}

// sum over the 4 corners of (u, v) of wu * wv * T; a, b: u = 0, 1 at v = 0;
// c, d: u = 0, 1 at v = 1.
float rtp_sum4(vec3 a, vec3 b, vec3 c, vec3 d, vec2 wu, vec2 wv)
{
    return wv.x * (wu.x * rtp_tex(a) + wu.y * rtp_tex(b)) +
           wv.y * (wu.x * rtp_tex(c) + wu.y * rtp_tex(d));
}

// sum over the 8 corners (X[a], Y[b], Z[c]) weighted WX[a] WY[b] WZ[c].
float rtp_sum8(vec2 X, vec2 Y, vec2 Z, vec2 WX, vec2 WY, vec2 WZ)
{
    return WZ.x * rtp_sum4(vec3(X.x, Y.x, Z.x), vec3(X.y, Y.x, Z.x),
                           vec3(X.x, Y.y, Z.x), vec3(X.y, Y.y, Z.x), WX, WY) +
           WZ.y * rtp_sum4(vec3(X.x, Y.x, Z.y), vec3(X.y, Y.x, Z.y),
                           vec3(X.x, Y.y, Z.y), vec3(X.y, Y.y, Z.y), WX, WY);
}

float rtp_cubic(vec3 q)
{
    vec3 c = q - 0.5;
    vec3 i = floor(c);
    vec3 p0, p1, g0;
    rtp_bs_value(i, c - i, p0, p1, g0);
    // mix keeps the partition of unity exact: g1 = 1 - g0
    float z0 = mix(mix(rtp_tex(vec3(p1.x, p1.y, p0.z)),
                       rtp_tex(vec3(p0.x, p1.y, p0.z)), g0.x),
                   mix(rtp_tex(vec3(p1.x, p0.y, p0.z)),
                       rtp_tex(vec3(p0.x, p0.y, p0.z)), g0.x), g0.y);
    float z1 = mix(mix(rtp_tex(vec3(p1.x, p1.y, p1.z)),
                       rtp_tex(vec3(p0.x, p1.y, p1.z)), g0.x),
                   mix(rtp_tex(vec3(p1.x, p0.y, p1.z)),
                       rtp_tex(vec3(p0.x, p0.y, p1.z)), g0.x), g0.y);
    return mix(z1, z0, g0.z);
}

// Gradient and Hessian through the 8-fetch scheme (kept for reference; the
// hit uses rtp_cubic_deriv below).
void rtp_cubic_deriv8(vec3 q, bool want_h, out vec3 g, out mat3 H)
{
    vec3 c = q - 0.5;
    vec3 i = floor(c);
    vec3 t = c - i;
    vec3 v0, v1, vg, d0, d1, dg;
    rtp_bs_value(i, t, v0, v1, vg);
    rtp_bs_deriv(i, t, d0, d1, dg);
    vec2 VX = vec2(v0.x, v1.x), VY = vec2(v0.y, v1.y), VZ = vec2(v0.z, v1.z);
    vec2 DX = vec2(d0.x, d1.x), DY = vec2(d0.y, d1.y), DZ = vec2(d0.z, d1.z);
    vec2 WVX = vec2(vg.x, 1.0 - vg.x), WVY = vec2(vg.y, 1.0 - vg.y),
         WVZ = vec2(vg.z, 1.0 - vg.z);
    vec2 WDX = vec2(dg.x, -dg.x), WDY = vec2(dg.y, -dg.y),
         WDZ = vec2(dg.z, -dg.z);
    g = vec3(rtp_sum8(DX, VY, VZ, WDX, WVY, WVZ),
             rtp_sum8(VX, DY, VZ, WVX, WDY, WVZ),
             rtp_sum8(VX, VY, DZ, WVX, WVY, WDZ));
    H = mat3(0.0);
    if (!want_h)
        return;
    // second derivative along an axis: L(x-1) - 2 L(x) + L(x+1), L linear
    // in that axis, the B-spline along the two others
    vec3 tq = q * u_inv_dsize;
    vec3 e = u_inv_dsize;
    float hxx = rtp_sum8(vec2(tq.x - e.x, tq.x + e.x), VY, VZ, vec2(1.0), WVY,
                         WVZ) -
                2.0 * rtp_sum4(vec3(tq.x, v0.y, v0.z), vec3(tq.x, v1.y, v0.z),
                               vec3(tq.x, v0.y, v1.z), vec3(tq.x, v1.y, v1.z),
                               WVY, WVZ);
    float hyy = rtp_sum8(VX, vec2(tq.y - e.y, tq.y + e.y), VZ, WVX, vec2(1.0),
                         WVZ) -
                2.0 * rtp_sum4(vec3(v0.x, tq.y, v0.z), vec3(v1.x, tq.y, v0.z),
                               vec3(v0.x, tq.y, v1.z), vec3(v1.x, tq.y, v1.z),
                               WVX, WVZ);
    float hzz = rtp_sum8(VX, VY, vec2(tq.z - e.z, tq.z + e.z), WVX, WVY,
                         vec2(1.0)) -
                2.0 * rtp_sum4(vec3(v0.x, v0.y, tq.z), vec3(v1.x, v0.y, tq.z),
                               vec3(v0.x, v1.y, tq.z), vec3(v1.x, v1.y, tq.z),
                               WVX, WVY);
    float hxy = rtp_sum8(DX, DY, VZ, WDX, WDY, WVZ);
    float hxz = rtp_sum8(DX, VY, DZ, WDX, WVY, WDZ);
    float hyz = rtp_sum8(VX, DY, DZ, WVX, WDY, WDZ);
    H = mat3(hxx, hxy, hxz, hxy, hyy, hyz, hxz, hyz, hzz);
}

// Gradient (voxel units) and, when want_h, the Hessian (voxel units) at the
// hit: the plain 64-tap sums over the 4x4x4 neighbourhood, 64 texel loads
// shared by all derivatives (cheaper on llvmpipe than 3x8 + 6x8 filtered
// fetches, and exact); indices clamped to the texture (clamp-to-edge). The
// texels come through the nearest sampler at their centres: on llvmpipe
// 1.75x faster than texelFetch, and the same values.
void rtp_cubic_deriv(vec3 q, bool want_h, out vec3 g, out mat3 H)
{
    vec3 c = q - 0.5;
    vec3 fi = floor(c);
    vec3 t = c - fi, t2 = t * t, t3 = t2 * t, u = 1.0 - t;
    vec3 w0 = u * u * u * (1.0 / 6.0);
    vec3 w1 = (4.0 - 6.0 * t2 + 3.0 * t3) * (1.0 / 6.0);
    vec3 w2 = (1.0 + 3.0 * t + 3.0 * t2 - 3.0 * t3) * (1.0 / 6.0);
    vec3 w3 = t3 * (1.0 / 6.0);
    vec3 d0 = -0.5 * u * u, d1 = 1.5 * t2 - 2.0 * t;
    vec3 d2 = 0.5 + t - 1.5 * t2, d3 = 0.5 * t2;
    vec4 WX = vec4(w0.x, w1.x, w2.x, w3.x), DX = vec4(d0.x, d1.x, d2.x, d3.x);
    vec4 SX = vec4(u.x, 3.0 * t.x - 2.0, 1.0 - 3.0 * t.x, t.x);
    vec4 WY = vec4(w0.y, w1.y, w2.y, w3.y), DY = vec4(d0.y, d1.y, d2.y, d3.y);
    vec4 SY = vec4(u.y, 3.0 * t.y - 2.0, 1.0 - 3.0 * t.y, t.y);
    vec4 WZ = vec4(w0.z, w1.z, w2.z, w3.z), DZ = vec4(d0.z, d1.z, d2.z, d3.z);
    vec4 SZ = vec4(u.z, 3.0 * t.z - 2.0, 1.0 - 3.0 * t.z, t.z);
#ifdef RTP_TEXELFETCH
    ivec3 i = ivec3(fi), hi = textureSize(u_vol, 0) - 1;
    ivec4 X = clamp(i.x + ivec4(-1, 0, 1, 2), ivec4(0), ivec4(hi.x));
    ivec4 Y = clamp(i.y + ivec4(-1, 0, 1, 2), ivec4(0), ivec4(hi.y));
    ivec4 Z = clamp(i.z + ivec4(-1, 0, 1, 2), ivec4(0), ivec4(hi.z));
#define RTP_TAP(a, b, c) texelFetch(u_vol, ivec3(a, b, c), 0).r
#else
    // texel centres as texture coordinates; clamp-to-edge clamps the
    // indices outside the brick, as the RTP_TEXELFETCH path (kept for
    // measurements) does with clamp()
    vec4 X = (fi.x + vec4(-0.5, 0.5, 1.5, 2.5)) * u_inv_dsize.x;
    vec4 Y = (fi.y + vec4(-0.5, 0.5, 1.5, 2.5)) * u_inv_dsize.y;
    vec4 Z = (fi.z + vec4(-0.5, 0.5, 1.5, 2.5)) * u_inv_dsize.z;
#define RTP_TAP(a, b, c) textureLod(u_voln, vec3(a, b, c), 0.0).r
#endif
    // per z: sums over y of the x-sums (value, d/dx, d2/dx2) weighted by
    // the y kernels
    vec4 zv = vec4(0.0), zdx = vec4(0.0), zdy = vec4(0.0);
    vec4 zxx = vec4(0.0), zyy = vec4(0.0), zxy = vec4(0.0);
    for (int z = 0; z < 4; z++) {
        vec4 rv, rd, rs;
        for (int y = 0; y < 4; y++) {
            vec4 r = vec4(RTP_TAP(X.x, Y[y], Z[z]), RTP_TAP(X.y, Y[y], Z[z]),
                          RTP_TAP(X.z, Y[y], Z[z]), RTP_TAP(X.w, Y[y], Z[z]));
            rv[y] = dot(r, WX);
            rd[y] = dot(r, DX);
            rs[y] = dot(r, SX);
        }
        zv[z] = dot(rv, WY);
        zdx[z] = dot(rd, WY);
        zdy[z] = dot(rv, DY);
        if (want_h) {
            zxx[z] = dot(rs, WY);
            zyy[z] = dot(rv, SY);
            zxy[z] = dot(rd, DY);
        }
    }
    rtp_nfetch += 64;
    g = vec3(dot(zdx, WZ), dot(zdy, WZ), dot(zv, DZ));
    H = mat3(0.0);
    if (!want_h)
        return;
    float hxx = dot(zxx, WZ), hyy = dot(zyy, WZ), hzz = dot(zv, SZ);
    float hxy = dot(zxy, WZ), hxz = dot(zdx, DZ), hyz = dot(zdy, DZ);
    H = mat3(hxx, hxy, hxz, hxy, hyy, hyz, hxz, hyz, hzz);
}
