// View-space position of a pixel from its linear view depth (positive distance along -z).
// Needs the uniforms the screen pass sets: u_resolution (pixels) and u_tan_half_fov
// (tan of half the horizontal and vertical fields of view). frag_xy is in GL window
// coordinates (origin bottom-left, pixel centres at .5), as gl_FragCoord.xy.
vec3 aob_view_position(vec2 frag_xy, float view_depth) {
    vec2 ndc = frag_xy / u_resolution * 2.0 - 1.0;
    return vec3(ndc * u_tan_half_fov * view_depth, -view_depth);
}
