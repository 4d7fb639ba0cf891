// Faces of a block grid, one quad per run of exposed faces decoded from
// u_quads ((first block << 3) | face, blocks in the run: along y for an x
// face, along x for the others), each clipped to u_vrlo..u_vrhi and
// widened by u_eps voxels. Two passes draw them: the proxy (seed 2.1.1's
// rasterized entry on the skip grid: non-below blocks, widened to cover
// ray rounding, no clip) and the occluder (raycaster/README.md, "Occlusion": blocks of the loader's
// coarse grid wholly above the isovalue, clipped to the region and inset,
// u_eps < 0, so a pixel whose ray meets the quad passes through the block
// with room for a sample on each side).
uniform usampler2D u_quads; // RG32UI runs (raycaster/render_int.h)
uniform mat4 u_proj;        // world -> clip, the pixel grid of the ray caster
uniform ivec3 u_gdim;       // blocks per axis
uniform float u_block;
uniform float u_eps;         // widening (voxels); < 0: an inset
uniform vec3 u_vrlo, u_vrhi; // clip box (grid voxels; +-1e30: none)
uniform vec3 u_dlo, u_sp;    // grid origin (voxels), spacing

out vec3 v_pos;

void main()
{
    // indexed: four corners a face, (0,0) (1,0) (1,1) (0,1), two triangles
    // 0 1 2 and 0 2 3 (raycaster/proxy.c), so each corner is shaded once
    int q = gl_VertexID >> 2, c = gl_VertexID & 3;
    uvec2 run = texelFetch(u_quads, ivec2(q & 4095, q >> 12), 0).rg;
    int face = int(run.x & 7u), bi = int(run.x >> 3u);
    ivec3 b = ivec3(bi % u_gdim.x, (bi / u_gdim.x) % u_gdim.y, bi / (u_gdim.x * u_gdim.y));
    int axis = face >> 1;
    int ext = int(run.y) - 1;
    ivec3 b1 = b + 1 + (axis == 0 ? ivec3(0, ext, 0) : ivec3(ext, 0, 0));
    // the plane moves out by u_eps, the sides twice that for the proxy:
    // a run's long side meets its neighbours' faces with corners of its
    // own (a T-junction), so faces meeting at an edge overlap there by
    // u_eps instead of sharing it, and a ray through the widened edge
    // cannot slip between them (more cover only starts a march earlier)
    vec3 lo0 = max(vec3(b) * u_block, u_vrlo), hi0 = min(vec3(b1) * u_block, u_vrhi);
    float side = u_eps > 0.0 ? 2.0 * u_eps : u_eps;
    vec3 lo = lo0 - side, hi = hi0 + side;
    lo[axis] = lo0[axis] - u_eps;
    hi[axis] = hi0[axis] + u_eps;
    bool s = c == 1 || c == 2, t = c >= 2;
    // one winding seen from outside the block: back faces are culled
    if ((face & 1) == 0) {
        bool w = s;
        s = t;
        t = w;
    }
    vec3 p;
    int a1 = axis == 2 ? 0 : axis + 1, a2 = axis == 0 ? 2 : axis - 1;
    p[axis] = (face & 1) != 0 ? hi[axis] : lo[axis];
    p[a1] = s ? hi[a1] : lo[a1];
    p[a2] = t ? hi[a2] : lo[a2];
    v_pos = (p + u_dlo) * u_sp;
    gl_Position = u_proj * vec4(v_pos, 1.0);
}
