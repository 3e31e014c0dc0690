#version 430
// Positions and normals arrive already in view space (transformed on the CPU in float64,
// camera-relative), so only the projection happens here.
uniform mat4 u_projection;
in vec3 in_position;
in vec3 in_normal;
in vec4 in_plane;  // the triangle's plane in view space: unit normal n and offset c, n . p = c
out vec3 v_position;
out vec3 v_normal;
flat out vec4 v_plane;

void main() {
    v_position = in_position;
    v_normal = in_normal;
    v_plane = in_plane;
    gl_Position = u_projection * vec4(in_position, 1.0);
}
