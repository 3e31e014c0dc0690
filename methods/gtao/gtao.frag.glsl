#version 430
// Ground-truth-based ambient occlusion: Jimenez, Wu, Pesce and Jarabo, "Practical Realtime
// Strategies for Accurate Indirect Occlusion", SIGGRAPH 2016 course (Activision tech report
// ATVI-TR-16-01). SLICES, STEPS, RADIUS, MAX_RADIUS_PX, FALLOFF_RANGE, THICKNESS, JITTER and SEED
// are #defines injected from the Python declaration (methods/gtao/__init__.py); oracle.py repeats
// this arithmetic in NumPy.
#include "prologue.glsl"
#include "pcg3d.glsl"
#include "jitter.glsl"
#include "horizon_slice.glsl"
#include "march.glsl"

// The fade of a sample at distance r < R: 1 up to (1 - FALLOFF_RANGE) R, then linearly to 0 at R;
// FALLOFF_RANGE = 0 is the hard cut at R of the AO definition with no falloff.
float gtao_fade(float r) {
    float range = float(FALLOFF_RANGE) * float(RADIUS);
    return range > 0.0 ? clamp((float(RADIUS) - r) / range, 0.0, 1.0) : 1.0;
}

// The depths of one side's STEPS samples, the j-th (1-based) at texel px + j * step_vec (clamped).
// A slice's fetches all come before its arithmetic: llvmpipe calls a function for each texel fetch,
// and every vector value live across a call is stored and reloaded around it (docs/methods.md, "Fetches before arithmetic").
void gtao_fetch_side(vec2 step_vec, out float depth[STEPS]) {
    ivec2 size = ivec2(u_resolution);
    for (int j = 1; j <= STEPS; ++j) {
        ivec2 texel = ivec2(floor(gl_FragCoord.xy + step_vec * float(j)));
        depth[j - 1] = texelFetch(u_view_depth, clamp(texel, ivec2(0), size - 1), 0).r;
    }
}

// The cosine of one side's horizon angle (measured from V): the highest sample within R, or -1
// (straight behind) when none is. A faded sample's cosine is blended towards -1 by its fade. The
// thickness heuristic (the paper's section on thin occluders): a sample below the current horizon
// pulls the horizon down by the fraction THICKNESS of the gap, so an occluder with open space
// behind it (its far samples lower again) hides less than a solid height field would; 0 keeps
// the plain maximum.
// The pixel is p = z * ray0; the step's sample rays change by ray_step per step. Samples are taken
// in the slice's frame (aobench/glsl/march.glsl), where v = -ray0 / |ray0| and
// d.v = ((1 + c^2) d.z - a0 d_along) / |ray0|: a multiply and a multiply-add per sample.
float gtao_horizon_cos(float depth[STEPS], float z, AobMarchFrame frame, float inv_ray_len, float steps_inside) {
    float horizon = -1.0;
    float v_z = frame.cross_scale * inv_ray_len, v_along = frame.a0 * inv_ray_len;
    for (int j = 1; j <= STEPS; ++j) {
        // Branch-light, as HBAO's march: every step is decided by selects (a uniform trip count is
        // what a SIMD rasterizer such as llvmpipe runs fastest). Samples that leave the screen end
        // the march: nothing is known beyond the border.
        bool marching = float(j) <= steps_inside;
        float zs = depth[j - 1];
        float dz = z - zs;  // d.z
        float d_along = aob_march_along(frame, z, zs, float(j));
        float r2 = d_along * d_along + frame.cross_scale * (dz * dz);
        float inv_r = inversesqrt(r2);
        float r = r2 * inv_r;
        // Only occluders within R count. zs > 0 is all of the background rule (aob_is_background)
        // that needs testing: an infinite or NaN depth makes r infinite or NaN, as r2 = 0 does
        // (0 * inf), and either fails r < R, so a select never reads the NaN of inv_r.
        bool counts = marching && zs > 0.0 && r < float(RADIUS);
        float c = mix(-1.0, (v_z * dz - v_along * d_along) * inv_r, gtao_fade(r));
        float raised = c > horizon ? c : mix(horizon, c, float(THICKNESS));
        horizon = counts ? raised : horizon;
    }
    return horizon;
}

// The paper's inner integral over [0, h] (either sign of h) of cos(theta - gamma) |sin theta|: the
// projected-cosine measure of that arc of the slice, up to the normal's projected length, as
// 0.25 (-cos(2h - gamma) + cos gamma + 2h sin gamma). Summed over the two sides, the angles enter
// only through h_pos + h_neg, whose cosine and sine come from the sides' cosines and sines (which the
// horizon search has without a trigonometric call): one atan per slice instead of an acos per side.
// cos(2h - gamma) by the double-angle identities; cs = (cos h, sin h).
float gtao_cos_2h_minus_gamma(vec2 cs, AobSlice s) {
    return (cs.x * cs.x - cs.y * cs.y) * s.cos_gamma + 2.0 * cs.y * cs.x * s.sin_gamma;
}

void main() {
    AobPixel pix;
    if (!aob_pixel(pix)) {
        out_accessibility = 1.0;  // the wrapper writes NaN on background pixels
        return;
    }
    vec3 v = normalize(-pix.p);
    vec3 ray0 = aob_view_ray(gl_FragCoord.xy);
    vec2 ray_per_px = aob_view_ray_per_px();
    float inv_ray_len = inversesqrt(dot(ray0, ray0));
    float step_px = aob_radius_px(pix.z) / float(STEPS);
    vec2 jitter = aob_jitter(pix.px);

    float visibility = 0.0, hemisphere = 0.0;
    // A do-while, not a for: llvmpipe runs a loop that NIR leaves rolled (this one is too large to
    // unroll) under lane masks, and a for loop's exit test at the top lets one more pass run the whole
    // body, fetches included, with every lane off; the test at the end stops after the last pass
    // (docs/methods.md, "Loops on llvmpipe").
    int k = 0;
    do {
        // slices cover half a turn: each one marches both ways
        float phi = AOB_PI * (float(k) + jitter.x) / float(SLICES);
        vec2 dir = vec2(cos(phi), sin(phi));
        vec2 step_vec = aob_slice_step(dir, step_px, jitter.y);
        float depth_pos[STEPS], depth_neg[STEPS];
        gtao_fetch_side(step_vec, depth_pos);
        gtao_fetch_side(-step_vec, depth_neg);
        AobSlice s = aob_slice(dir, step_px, jitter.y, v, pix.n);
        // horizon angles on either side, clamped to the normal's hemisphere [gamma - pi/2, gamma + pi/2],
        // with their cosines and sines: a clamped side's are those of gamma +- pi/2
        // one frame and one on-screen count for both sides (aobench/glsl/march.glsl)
        AobMarchFrame frame = aob_march_frame(ray0.xy, s.step_vec * ray_per_px);
        vec2 steps_inside = aob_steps_on_screen(pix.px, s.step_vec, ivec2(u_resolution));
        float c_pos = gtao_horizon_cos(depth_pos, pix.z, frame, inv_ray_len, steps_inside.x);
        float c_neg = gtao_horizon_cos(depth_neg, pix.z, aob_march_frame_reversed(frame), inv_ray_len, steps_inside.y);
        // h_pos = acos(c_pos) in [0, pi] and -h_neg = acos(c_neg) in [0, pi], where cos decreases: a side
        // is clamped when its cosine is below that of its bound, cos(gamma + pi/2) = -sin gamma and
        // cos(pi/2 - gamma) = sin gamma
        bool clamp_pos = c_pos < -s.sin_gamma, clamp_neg = c_neg < s.sin_gamma;
        vec2 cs_pos = clamp_pos ? vec2(-s.sin_gamma, s.cos_gamma) : vec2(c_pos, sqrt(max(1.0 - c_pos * c_pos, 0.0)));
        vec2 cs_neg = clamp_neg ? vec2(s.sin_gamma, -s.cos_gamma) : vec2(c_neg, -sqrt(max(1.0 - c_neg * c_neg, 0.0)));
        // h_pos + h_neg in [-pi, pi] from its sine and cosine; its sign is exact from the cosines
        // (h_pos >= -h_neg where cos h_pos <= cos h_neg), so a sum of +-pi, whose sine rounds to
        // either sign, is never read as the other end
        float sin_sum = cs_pos.y * cs_neg.x + cs_pos.x * cs_neg.y;
        float cos_sum = cs_pos.x * cs_neg.x - cs_pos.y * cs_neg.y;
        float h_sum = atan(cs_pos.x <= cs_neg.x ? abs(sin_sum) : -abs(sin_sum), cos_sum);
        visibility += s.normal_length * 0.25 * (2.0 * s.cos_gamma + 2.0 * h_sum * s.sin_gamma
            - gtao_cos_2h_minus_gamma(cs_neg, s) - gtao_cos_2h_minus_gamma(cs_pos, s));
        hemisphere += s.normal_length * (s.cos_gamma + s.gamma * s.sin_gamma);
    } while (++k < SLICES);
    // The paper divides by the number of slices: its slice average integrates the hemisphere to 1
    // only for directions spread evenly over the half turn. Snapped steps bend the directions
    // towards the texel grid (a 2-texel step allows only 8 of them), and the average of an open
    // plane seen at an angle then reads as low as 0.91 (measured at 4 slices). Dividing by the same slices' integral of
    // the whole hemisphere instead makes every open surface read 1, and both agree as the snapped
    // directions approach even spacing (docs/methods.md, "gtao").
    out_accessibility = hemisphere > 0.0 ? clamp(visibility / hemisphere, 0.0, 1.0) : 1.0;
}
