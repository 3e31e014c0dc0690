#version 430
// Channels are compiled in on request (WITH_VIEW_DEPTH, WITH_VIEW_NORMAL) so a G-buffer holds
// only what the experiment's methods declare they need.
in vec3 v_position;
in vec3 v_normal;
#ifdef WITH_VIEW_DEPTH
layout(location = VIEW_DEPTH_LOCATION) out float out_view_depth;
#endif
#ifdef WITH_VIEW_NORMAL
layout(location = VIEW_NORMAL_LOCATION) out vec4 out_view_normal;
#endif

void main() {
#ifdef WITH_VIEW_DEPTH
    // Interpolated (perspective-correct) view-space z at the pixel centre: more precise than
    // reconstructing it from the non-linear window depth.
    out_view_depth = -v_position.z;
#endif
#ifdef WITH_VIEW_NORMAL
    // Two-sided surfaces: the normal faces the camera. The reference applies the same rule
    // (flip when the geometric normal faces away from the ray), so both see the same side.
    vec3 n = normalize(v_normal);
    out_view_normal = vec4(gl_FrontFacing ? n : -n, 0.0);
#endif
}
