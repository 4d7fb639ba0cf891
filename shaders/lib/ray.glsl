// A pixel's ray and its slab test against a box (docs/CONVENTIONS.md),
// shared by raycast.frag and reject.frag: the reject pass must drop exactly
// the rays the ray caster would leave, so both compute them here.

uniform vec3 u_eye, u_f, u_ra, u_ua; // ray basis: u_ra = (W/H) a r, u_ua = a u
uniform ivec2 u_img;                 // whole image W, H
uniform ivec2 u_tile;                // tile origin (pixels, y down)

// The unit direction of this fragment's pixel ray (the tile's origin added:
// a pixel's ray does not depend on the tile it is cast in).
vec3 pixel_dir()
{
    vec2 pix = vec2(u_tile) + floor(gl_FragCoord.xy) + 0.5;
    vec2 ndc = vec2(2.0 * pix.x / float(u_img.x) - 1.0,
                    1.0 - 2.0 * pix.y / float(u_img.y));
    return normalize(u_f + ndc.x * u_ra + ndc.y * u_ua);
}

// d with its components near 0 pushed to 1e-30 (positive), so 1 / d is finite.
vec3 dir_nonzero(vec3 d)
{
    return mix(d, vec3(1e-30), lessThan(abs(d), vec3(1e-30)));
}

// Exit distance of the ray from the box [lo, hi] (world); inv = 1 / dir.
float slab_exit(vec3 lo, vec3 hi, vec3 inv)
{
    vec3 ta = (lo - u_eye) * inv, tb = (hi - u_eye) * inv;
    vec3 m = max(ta, tb);
    return min(min(m.x, m.y), m.z);
}

// Entry distance of the ray into the box [lo, hi] (world).
float slab_entry(vec3 lo, vec3 hi, vec3 inv)
{
    vec3 ta = (lo - u_eye) * inv, tb = (hi - u_eye) * inv;
    vec3 m = min(ta, tb);
    return max(max(m.x, m.y), m.z);
}
