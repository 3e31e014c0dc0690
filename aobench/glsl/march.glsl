// How many whole-texel steps of a march stay on screen: step j (1-based) of `step_vec` from pixel
// `px` lands on texel px + j * step_vec, which is on screen for j <= the returned count (STEPS
// along a step of 0 on both axes never leaves). Horizon methods stop a march at the border (nothing
// is known beyond it), and one compare of j against this count per sample replaces the four
// bounds compares of each texel. .x counts the march along step_vec, .y the one against it (GTAO's
// two sides). Exact with one division: room and the step's length m on an axis are whole numbers
// (m >= 1), so room / m has a fraction k / m (k < m) and (room + 0.5) / m one in [0.5 / m,
// 1 - 0.5 / m], which the four roundings of (room + 0.5) * m_other / (m.x m.y), each within 2^-24
// relative, never cross while room < 2^21 texels.
vec2 aob_steps_on_screen(ivec2 px, vec2 step_vec, ivec2 size) {
    vec2 room = mix(vec2(px), vec2(size - 1 - px), greaterThan(step_vec, vec2(0.0)));
    vec2 m = max(abs(step_vec), 1.0);
    float inv_mxy = 1.0 / (m.x * m.y);
    vec2 inv_m = vec2(m.y, m.x) * inv_mxy;
    vec4 fits = floor((vec4(room, vec2(size - 1) - room) + 0.5) * inv_m.xyxy);
    fits = mix(fits, vec4(1e30), equal(step_vec.xyxy, vec4(0.0)));
    return vec2(min(fits.x, fits.y), min(fits.z, fits.w));
}

// A march's samples in the frame of its slice (the plane through the eye that holds them): the
// pixel at depth z is p = z * ray0 and step t's sample at depth zs is zs * (ray0 + t * ray_step)
// (aobench/glsl/view_position.glsl). Split along the march (the unit image-plane direction of
// ray_step), across it and along z: every sample's ray has ray0's part across the march, c, so
// the offset d = sample - p has cross component (zs - z) c = -c d.z, and
// |d|^2 = d_along^2 + (1 + c^2) d.z^2. Per sample that is two multiply-adds and a subtraction
// instead of the unprojection and a 3-vector difference and dot product; equal up to rounding.
struct AobMarchFrame {
    float a0;           // ray0's part along the march
    float step_len;     // the ray's change per unit of t, along the march
    float cross_scale;  // 1 + c^2
};

AobMarchFrame aob_march_frame(vec2 ray0, vec2 ray_step) {
    AobMarchFrame f;
    // one inverse square root for the length and the unit direction (a square root and two divisions)
    float len2 = max(dot(ray_step, ray_step), 1e-30);
    float inv_len = inversesqrt(len2);
    f.step_len = len2 * inv_len;
    vec2 along = ray_step * inv_len;
    f.a0 = dot(ray0, along);
    float c = dot(ray0, vec2(-along.y, along.x));
    f.cross_scale = 1.0 + c * c;
    return f;
}

// d's component along the march for the sample at step t and depth zs (d.z is z - zs).
float aob_march_along(AobMarchFrame f, float z, float zs, float t) {
    return zs * (f.a0 + t * f.step_len) - z * f.a0;
}

// The frame of the march against ray_step (GTAO's other side): along and c change sign, so a0 does
// and 1 + c^2 does not; exactly aob_march_frame(ray0, -ray_step), without its square root and divisions.
AobMarchFrame aob_march_frame_reversed(AobMarchFrame f) {
    f.a0 = -f.a0;
    return f;
}
