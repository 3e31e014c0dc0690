// Per-pixel jitter of the screen-space horizon methods (HBAO, GTAO, the visibility bitmask): a
// rotation of the directions (a fraction of their period) and a step jitter in [0, 1) (0.5: none).
// Needs the defines of a `jitter` parameter with the choices none, hash and interleaved4x4 (JITTER,
// JITTER_NONE, JITTER_HASH; optionally spatiotemporal, JITTER_SPATIOTEMPORAL) and of a `seed`
// parameter (SEED), and pcg3d.glsl.
uniform int u_frame;  // the frame index on a camera path (0 for a fixed camera); only spatiotemporal reads it

vec2 aob_jitter(ivec2 px) {
#if JITTER == JITTER_NONE
    return vec2(0.0, 0.5);
#elif JITTER == JITTER_HASH
    // spatial-only pcg3d hash of (x, y, seed): the seed report's choice
    vec3 h = aob_pcg3d_unit(uvec3(px, uint(SEED)));
    return h.xy;
#elif defined(JITTER_SPATIOTEMPORAL) && JITTER == JITTER_SPATIOTEMPORAL
    // the spatial hash, Cranley-Patterson rotated by frame along Roberts' R2 sequence (the
    // reference's sampler, docs/definition.md, "The AO definition and the ground truth"): each pixel's rotations and
    // step offsets over the frames are a low-discrepancy sequence, which temporal accumulation averages
    // (Jimenez et al. 2016 rotate GTAO's slices per frame likewise); frame 0 is the hash mode's pattern
    vec3 h = aob_pcg3d_unit(uvec3(px, uint(SEED)));
    float k = float(u_frame);
    return fract(h.xy + k * vec2(0.7548776662466927, 0.5698402909980532));
#else
    // interleaved 4x4: 16 rotations over a tile, step jitters in Bayer order so the two are
    // uncorrelated; the seed shifts both patterns
    int x = px.x & 3, y = px.y & 3;
    int cell = x + 4 * y;
    int bayer = (((x ^ y) & 1) << 3) | ((y & 1) << 2) | ((((x ^ y) >> 1) & 1) << 1) | ((y >> 1) & 1);
    vec3 shift = aob_pcg3d_unit(uvec3(0u, 0u, uint(SEED)));
    return vec2(fract((float(cell) + 0.5) / 16.0 + shift.x), fract((float(bayer) + 0.5) / 16.0 + shift.y));
#endif
}
