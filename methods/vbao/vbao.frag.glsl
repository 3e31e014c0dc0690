#version 430
// Visibility-bitmask ambient occlusion: Therrien, Levesque and Gilet, "Screen Space Indirect
// Lighting with Visibility Bitmask", The Visual Computer 39 (2023). SLICES, STEPS, RADIUS,
// MAX_RADIUS_PX, THICKNESS, WEIGHTING, JITTER and SEED are #defines injected from the Python
// declaration (methods/vbao/__init__.py); oracle.py repeats this arithmetic in NumPy.
#include "prologue.glsl"
#include "pcg3d.glsl"
#include "jitter.glsl"
#include "horizon_slice.glsl"

// The paper's N = 32 sectors: one bit each of a uint over the slice's half circle of the normal's
// hemisphere, [gamma - pi/2, gamma + pi/2], sector b spanning [b, b + 1] pi / 32 from its start.
const int VBAO_SECTORS = 32;
const float VBAO_SECTOR_ANGLE = AOB_PI / 32.0;
// The constant thickness behind every sample (scene units), declared as a fraction of R so that it
// scales with the scene.
const float VBAO_THICKNESS = float(THICKNESS) * float(RADIUS);
// cos and sin of one sector's angle and of two: the sector boundaries' cosines by rotation
const vec2 VBAO_TURN = vec2(cos(VBAO_SECTOR_ANGLE), sin(VBAO_SECTOR_ANGLE));
const vec2 VBAO_TURN2 = vec2(cos(2.0 * VBAO_SECTOR_ANGLE), sin(2.0 * VBAO_SECTOR_ANGLE));

// The sectors whose centres lie in [lo, hi] (fractions of the half circle, in [0, 1]): a sector
// is occluded when its central direction is, the midpoint rule of the visibility over it, so an
// interval of width 0 (a sample on the tangent plane) occludes nothing.
uint vbao_sectors(float lo, float hi) {
    int first = int(ceil(lo * float(VBAO_SECTORS) - 0.5));
    int last = min(int(floor(hi * float(VBAO_SECTORS) - 0.5)), VBAO_SECTORS - 1);
    if (last < first) return 0u;
    int count = last - first + 1;
    uint run = count >= VBAO_SECTORS ? 0xffffffffu : (1u << uint(count)) - 1u;
    return run << uint(first);
}

// The signed slice angle (from V) of an offset d on the side `side` (+1 or -1) of the slice: in
// [0, pi] times the side, whatever rounding does to the tiny cross-slice component.
float vbao_angle(vec3 d, vec3 v, vec3 ortho, float side) {
    return side * atan(max(side * dot(d, ortho), 0.0), dot(d, v));
}

// The sectors one side of the slice occludes. Each sample within R is a surface of constant
// thickness along its pixel's view ray: its front at the sampled depth, its back VBAO_THICKNESS
// farther; the sectors between the front's and the back's angles are occluded (the paper's
// front and back horizons).
uint vbao_side(vec2 step_vec, float side, vec3 p, vec3 v, AobSlice s) {
    float start = s.gamma - AOB_HALF_PI;
    uint occluded = 0u;
    for (int j = 1; j <= STEPS; ++j) {
        vec2 pos = gl_FragCoord.xy + step_vec * (side * float(j));
        ivec2 texel = ivec2(floor(pos));
        // Samples that leave the screen end the march: nothing is known beyond the border.
        if (!aob_on_screen(texel)) break;
        float zs = texelFetch(u_view_depth, texel, 0).r;
        if (aob_is_background(zs)) continue;
        vec3 front = aob_view_position(pos, zs) - p;
        float r = length(front);
        if (!(r > 0.0 && r < float(RADIUS))) continue;  // only occluders within R count
        vec3 back = aob_view_position(pos, zs + VBAO_THICKNESS) - p;
        float t_front = clamp((vbao_angle(front, v, s.ortho, side) - start) / AOB_PI, 0.0, 1.0);
        float t_back = clamp((vbao_angle(back, v, s.ortho, side) - start) / AOB_PI, 0.0, 1.0);
        occluded |= vbao_sectors(min(t_front, t_back), max(t_front, t_back));
    }
    return occluded;
}

// The measure of the slice arc [0, theta] (either sign of theta) under the weighting: the solid
// angle's |sin t| (uniform) or the projected solid angle's cos(t - gamma) |sin t| (cosine, GTAO's
// inner integral), so each sector counts with its exact measure, not its share of the angle.
// ``c`` is cos(theta) (uniform) or cos(2 theta - gamma) (cosine), which the caller steps by rotation.
float vbao_measure(float theta, float gamma, float c) {
#if WEIGHTING == WEIGHTING_UNIFORM
    return sign(theta) * (1.0 - c);
#else
    return sign(theta) * 0.25 * (-c + cos(gamma) + 2.0 * theta * sin(gamma));
#endif
}

// (cos, sin) of the angle vbao_measure takes the cosine of, at theta.
vec2 vbao_measure_angle(float theta, float gamma) {
#if WEIGHTING == WEIGHTING_UNIFORM
    return vec2(cos(theta), sin(theta));
#else
    return vec2(cos(2.0 * theta - gamma), sin(2.0 * theta - gamma));
#endif
}

void main() {
    AobPixel pix;
    if (!aob_pixel(pix)) {
        out_accessibility = 1.0;  // the wrapper writes NaN on background pixels
        return;
    }
    vec3 v = normalize(-pix.p);
    float step_px = aob_radius_px(pix.z) / float(STEPS);
    vec2 jitter = aob_jitter(pix.px);

    float visibility = 0.0, hemisphere = 0.0;
    // A do-while, not a for: a rolled for loop on llvmpipe runs its body once more with every lane off
    // (docs/methods.md, "Loops on llvmpipe", as hbao).
    int k = 0;
    do {
        // slices cover half a turn: each one marches both ways
        float phi = AOB_PI * (float(k) + jitter.x) / float(SLICES);
        AobSlice s = aob_slice(vec2(cos(phi), sin(phi)), step_px, jitter.y, v, pix.n);
        uint occluded = vbao_side(s.step_vec, 1.0, pix.p, v, s) | vbao_side(s.step_vec, -1.0, pix.p, v, s);
        float start = s.gamma - AOB_HALF_PI;
        // the sector boundaries' cosines by rotation from the first (two trigonometric calls a slice,
        // not one a sector; rounding grows by about an ulp a sector)
#if WEIGHTING == WEIGHTING_UNIFORM
        vec2 turn = VBAO_TURN;
#else
        vec2 turn = VBAO_TURN2;
#endif
        vec2 cs = vbao_measure_angle(start, s.gamma);
        float first = vbao_measure(start, s.gamma, cs.x);
        float below = first;
        float visible = 0.0;
        for (int b = 0; b < VBAO_SECTORS; ++b) {
            cs = vec2(cs.x * turn.x - cs.y * turn.y, cs.y * turn.x + cs.x * turn.y);
            float above = vbao_measure(start + float(b + 1) * VBAO_SECTOR_ANGLE, s.gamma, cs.x);
            visible += (occluded & (1u << uint(b))) == 0u ? above - below : 0.0;
            below = above;
        }
#if WEIGHTING == WEIGHTING_UNIFORM
        // the half circle's solid-angle measure is 2 for any gamma
        visibility += visible;
        hemisphere += 2.0;
#else
        visibility += s.normal_length * visible;
        hemisphere += s.normal_length * (below - first);
#endif
    } while (++k < SLICES);
    // Divided by the same slices' measure of the whole hemisphere, not by their number, as GTAO
    // does (methods/gtao/gtao.frag.glsl): snapped directions are not spread evenly.
    out_accessibility = hemisphere > 0.0 ? clamp(visibility / hemisphere, 0.0, 1.0) : 1.0;
}
