// Shading modes of docs/CONVENTIONS.md: Blinn-Phong headlight, normals,
// depth, curvature maps (mean, Gaussian, k1/k2 2D). Colours in [0, 1].

#define RTP_SHADE_PHONG 1
#define RTP_SHADE_NORMALS 2
#define RTP_SHADE_DEPTH 3
#define RTP_SHADE_CURV_MEAN 4
#define RTP_SHADE_CURV_GAUSS 5
#define RTP_SHADE_CURV_2D 6
#define RTP_SHADE_CURV_RAW 7

vec3 rtp_diverging(float x)
{
    vec3 blue = vec3(0.23, 0.30, 0.75), white = vec3(0.87),
         red = vec3(0.71, 0.02, 0.15);
    return x < 0.0 ? mix(white, blue, -x) : mix(white, red, x);
}

// n: outward normal (unit), d: ray direction, t: hit distance, k: k1, k2,
// D: 0.1 |region diagonal|, near/far: depth-mode range, base: the
// surface's Phong colour.
vec3 rtp_shade(int mode, vec3 n, vec3 d, float t, vec2 k, float D,
               float near, float far, vec3 base)
{
    vec3 V = -d;
    vec3 ns = dot(n, V) >= 0.0 ? n : -n;
    float lambert = max(dot(ns, V), 0.0);
    if (mode == RTP_SHADE_NORMALS)
        return 0.5 * n + 0.5;
    if (mode == RTP_SHADE_DEPTH)
        return vec3(clamp(1.0 - (t - near) / (far - near), 0.0, 1.0));
    if (mode >= RTP_SHADE_CURV_MEAN) {
        float s = 0.35 + 0.65 * lambert;
        if (mode == RTP_SHADE_CURV_MEAN)
            return s * rtp_diverging(clamp(D * 0.5 * (k.x + k.y), -1.0, 1.0));
        if (mode == RTP_SHADE_CURV_GAUSS) {
            float K = k.x * k.y;
            return s * rtp_diverging(clamp(D * sign(K) * sqrt(abs(K)), -1.0,
                                           1.0));
        }
        float u = clamp(D * k.x, -1.0, 1.0), v = clamp(D * k.y, -1.0, 1.0);
        return s * vec3(0.5 + 0.5 * u, 0.5 + 0.5 * v, 0.5 - 0.25 * (u + v));
    }
    // L = V: the specular term max(ns.V, 0)^32 equals the Lambert term ^32
    float s2 = lambert * lambert, s4 = s2 * s2, s8 = s4 * s4, s16 = s8 * s8;
    float spec = s16 * s16;
    return 0.15 * base + 0.75 * lambert * base + vec3(0.25 * spec);
}
