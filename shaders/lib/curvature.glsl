// Principal curvatures from the gradient and Hessian (world units):
// n = -g/|g|, P = I - n n^T, G = -P H P / |g|, T = trace(G), F = |G|_F,
// k1,2 = (T +- sqrt(max(2F^2 - T^2, 0))) / 2 (docs/CONVENTIONS.md).

vec2 rtp_curvatures(vec3 g, mat3 H)
{
    float gl = length(g);
    if (gl <= 0.0)
        return vec2(0.0);
    vec3 n = -g / gl;
    mat3 P = mat3(1.0) - outerProduct(n, n);
    mat3 G = -(P * H * P) / gl;
    float T = G[0][0] + G[1][1] + G[2][2];
    float F2 = dot(G[0], G[0]) + dot(G[1], G[1]) + dot(G[2], G[2]);
    float s = sqrt(max(2.0 * F2 - T * T, 0.0));
    return vec2(0.5 * (T + s), 0.5 * (T - s));
}
