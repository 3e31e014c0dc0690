#version 430
// Channels are compiled in on request (WITH_VIEW_DEPTH, WITH_VIEW_NORMAL, WITH_VIEW_NORMAL_GEO) so a
// G-buffer holds only what the experiment's methods (and the height-field reference) need.
uniform vec2 u_resolution;                 // width, height in pixels
uniform vec2 u_tan_half_fov;               // tan(fov_x / 2), tan(fov_y / 2)
uniform float u_near;
uniform float u_inv_log2_far_over_near;    // 1 / log2(far / near)
in vec3 v_position;
in vec3 v_normal;
flat in vec4 v_plane;
#ifdef WITH_VIEW_DEPTH
layout(location = VIEW_DEPTH_LOCATION) out float out_view_depth;
#endif
#ifdef WITH_VIEW_NORMAL
layout(location = VIEW_NORMAL_LOCATION) out vec4 out_view_normal;
#endif
#ifdef WITH_VIEW_NORMAL_GEO
layout(location = VIEW_NORMAL_GEO_LOCATION) out vec4 out_view_normal_geo;
#endif

void main() {
    // View depth where the pixel centre's ray meets the triangle's plane (computed in float64 on
    // the CPU): the ray is (ndc * tan_half_fov, -1), so the depth is the ray parameter
    // t = c / (n . ray). Exact to a few ulps however large the triangle, where the interpolated
    // -v_position.z cancels the large corner values (3.5e-3 off for a floor of 1e6 units, 1.3e-4
    // for slivers 1e-3 wide: the stress suite's triangle cases). A ray parallel to the plane (no
    // finite positive t) keeps the interpolated depth.
    vec2 ndc = gl_FragCoord.xy / u_resolution * 2.0 - 1.0;
    float z = v_plane.w / dot(v_plane.xyz, vec3(ndc * u_tan_half_fov, -1.0));
    if (!(z > 0.0) || isinf(z)) z = -v_position.z;
#ifdef LOG_DEPTH
    // Logarithmic depth for the depth test (B. Kemen, "Logarithmic Depth Buffer", Outerra blog,
    // 2009), compiled in above raster.LOG_DEPTH_ABOVE (far / near = 1e4): the 24-bit buffer then
    // resolves the same relative depth step ln(far / near) * 2^-24 everywhere (1.1e-6 at 1e8), where
    // OpenGL's projective depth resolves (z / near) * 2^-24: at far / near = 1e8 that gave the floor
    // behind a sphere 120 of its 2752 pixels, and at 1e16 lost every pixel (the stress suite's
    // near/far cases). Monotonic in z, so the nearest surface wins as before; GL has clipped depths
    // outside [near, far] already.
    gl_FragDepth = log2(z / u_near) * u_inv_log2_far_over_near;
#endif
#ifdef WITH_VIEW_DEPTH
    out_view_depth = z;
#endif
#ifdef WITH_VIEW_NORMAL_GEO
    // The triangle's own plane (its geometric normal), turned to the camera by the same rule as the
    // shading normal below, so for face-normal objects the two channels are the same value. A
    // deferred renderer writes it from the same triangle as the depth; the height-field reference
    // cuts each pixel's AO hemisphere with it, where the depths alone do not say which facet a pixel
    // next to a facet edge lies on.
    out_view_normal_geo = vec4(gl_FrontFacing ? v_plane.xyz : -v_plane.xyz, 0.0);
#endif
#ifdef WITH_VIEW_NORMAL
    // Two-sided surfaces: the normal faces the camera. The reference applies the same rule
    // (flip when the geometric normal faces away from the ray), so both see the same side.
    // Face-normal objects have zero corner normals (raster.triangle_soup) and use the exact flat
    // normal of the triangle's plane; vertex-normal objects interpolate theirs.
    vec3 n = v_normal == vec3(0.0) ? v_plane.xyz : normalize(v_normal);
    out_view_normal = vec4(gl_FrontFacing ? n : -n, 0.0);
#endif
}
