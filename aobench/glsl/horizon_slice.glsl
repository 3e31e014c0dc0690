// The slice of the slice-based horizon methods: GTAO (Jimenez, Wu, Pesce and Jarabo 2016) and the
// visibility bitmask (Therrien, Levesque and Gilet 2023). A slice is the plane through the eye that
// holds the pixel's view ray and one screen direction: the samples marched along that direction
// (both ways) lie in it, so angles measured in it are exact, not an orthographic approximation.
// Angles are signed, measured from the view vector V (pixel to eye), positive on the side of the
// screen step. The hemisphere of the normal n covers [gamma - pi/2, gamma + pi/2] in the slice,
// gamma being the angle of n projected into the slice plane (docs/methods.md, "gtao").
// Needs prologue.glsl (AOB_PI, AOB_HALF_PI).

struct AobSlice {
    vec2 step_vec;       // screen step of the positive side (whole texels)
    vec3 ortho;          // unit in-plane direction orthogonal to V, towards the positive side
    float gamma;         // angle from V to the projected normal, in [-pi/2, pi/2]
    float normal_length; // length of the normal projected into the slice plane
    float cos_gamma;     // cos and sin of gamma, from the projected normal (no trigonometric call)
    float sin_gamma;
};

// The slice's screen step alone (aob_slice below takes it too), so that a march can fetch its
// samples before the rest of the slice is computed.
vec2 aob_slice_step(vec2 dir, float step_px, float step_jitter) {
    vec2 step_vec = floor(dir * (step_px * (0.5 + step_jitter)) + 0.5);
    return step_vec == vec2(0.0) ? floor(dir + 0.5) : step_vec;
}

// The slice of screen direction `dir` (unit) at view position p (view vector v = normalize(-p)),
// unit normal n, samples `step_px` apart scaled by the step jitter in [0.5, 1.5). The step is
// snapped to whole texels, as HBAO's is (docs/methods.md, "hbao"): every sample is a texel
// centre on one screen line through the pixel, so its reconstructed position matches its texel
// and lies in the slice plane of the snapped direction.
AobSlice aob_slice(vec2 dir, float step_px, float step_jitter, vec3 v, vec3 n) {
    AobSlice s;
    s.step_vec = aob_slice_step(dir, step_px, step_jitter);
    vec3 d = vec3(normalize(s.step_vec), 0.0);
    // the screen direction is the view-space direction (d, 0): pixels are square
    s.ortho = normalize(d - v * dot(d, v));
    // n's components on the slice plane's two axes, V and ortho: its projection
    float nv = dot(n, v), no = dot(n, s.ortho);
    s.normal_length = sqrt(nv * nv + no * no);
    // a normal facing away from the viewer (corrupt input) is clamped to grazing
    // (GLSL leaves atan(0, 0) undefined: a normal along the slice's axis gets 0)
    bool projects = s.normal_length > 1e-20;
    s.gamma = projects ? clamp(atan(no, nv), -AOB_HALF_PI, AOB_HALF_PI) : 0.0;
    // (nv, no) / |.| is (cos, sin) of the unclamped angle; a clamped one (nv < 0) is +-pi/2
    float inv_length = projects ? 1.0 / s.normal_length : 0.0;
    s.cos_gamma = projects ? max(nv, 0.0) * inv_length : 1.0;
    s.sin_gamma = projects ? (nv >= 0.0 ? no * inv_length : (no >= 0.0 ? 1.0 : -1.0)) : 0.0;
    return s;
}
