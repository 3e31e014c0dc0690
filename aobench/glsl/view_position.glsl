// View-space position of a pixel from its linear view depth (positive distance along -z).
// Needs the uniforms the screen pass sets: u_resolution (pixels) and u_tan_half_fov
// (tan of half the horizontal and vertical fields of view). frag_xy is in GL window
// coordinates (origin bottom-left, pixel centres at .5), as gl_FragCoord.xy.
vec3 aob_view_position(vec2 frag_xy, float view_depth) {
    vec2 ndc = frag_xy / u_resolution * 2.0 - 1.0;
    return vec3(ndc * u_tan_half_fov * view_depth, -view_depth);
}

// The same position as a multiply-add: view_depth * aob_view_ray(frag_xy), and a ray that moves
// linearly with the window position, by aob_view_ray_per_px() per pixel. A march along a screen
// line then reconstructs each sample with one multiply-add per component from a ray stepped per
// sample, instead of the full unprojection (equal to it up to float rounding).
vec3 aob_view_ray(vec2 frag_xy) {
    return vec3((frag_xy / u_resolution * 2.0 - 1.0) * u_tan_half_fov, -1.0);
}
vec2 aob_view_ray_per_px() { return 2.0 * u_tan_half_fov / u_resolution; }
