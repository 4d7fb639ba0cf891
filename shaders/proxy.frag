// Proxy pass: the distance from the eye to the nearest exposed face of a
// non-below block (depth test LESS keeps the nearest); the march starts
// there, since every sample before it lies in a below block.
uniform vec3 u_peye;

in vec3 v_pos;
layout(location = 0) out vec4 o_t;

void main()
{
    o_t = vec4(length(v_pos - u_peye), 0.0, 0.0, 0.0);
}
