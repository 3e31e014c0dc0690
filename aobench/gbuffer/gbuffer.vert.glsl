#version 430
// Positions and normals arrive already in view space (transformed on the CPU in float64,
// camera-relative), so only the projection happens here.
uniform mat4 u_projection;
in vec3 in_position;
in vec3 in_normal;
out vec3 v_position;
out vec3 v_normal;

void main() {
    v_position = in_position;
    v_normal = in_normal;
    gl_Position = u_projection * vec4(in_position, 1.0);
}
