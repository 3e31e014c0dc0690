#version 430
// temporal: exponential history with reprojection (docs/methods.md, "Post passes"; after Karis, "High-quality
// temporal supersampling", SIGGRAPH 2014 courses, without the jitter of the projection). Each hit
// pixel of this frame is moved to the previous frame's view space by u_reproject (V(k-1) V(k)^-1) and
// projected there; the previous output is read bilinearly at that position, from the four texels
// around it, and is used only when every tap of non-zero weight is hit with a view depth within
// DEPTH_TOLERANCE (relative) of the point's own depth there (else a disocclusion: this frame's value
// alone). With CLAMP the history is clamped to the min and max of the 3x3 hit neighbourhood of this
// frame's input. Output: mix(history, input, ALPHA). aobench/temporal.py (reprojected) is the same
// reprojection in NumPy; change both together.
#include "prologue.glsl"

uniform sampler2D u_source;      // this frame's input, bottom-first
uniform sampler2D u_history;     // the previous frame's output, bottom-first
uniform sampler2D u_prev_depth;  // the previous frame's G-buffer view depth, bottom-first
uniform mat4 u_reproject;        // this frame's view space to the previous frame's
uniform vec2 u_prev_tan_half_fov;
uniform vec2 u_prev_resolution;
uniform int u_has_history;       // 0 on a path's first frame

void main() {
    AobPixel pix;
    bool surface = aob_pixel(pix);
    float current = texelFetch(u_source, pix.px, 0).r;
    if (!surface || u_has_history == 0) {
        out_accessibility = current;
        return;
    }
    vec3 q = (u_reproject * vec4(pix.p, 1.0)).xyz;
    float zq = -q.z;
    if (!(zq > 0.0)) {
        out_accessibility = current;
        return;
    }
    // window coordinates of the previous frame (origin bottom-left, texel centres at .5)
    vec2 xy = (q.xy / (zq * u_prev_tan_half_fov) * 0.5 + 0.5) * u_prev_resolution;
    vec2 f = xy - 0.5;
    vec2 base = floor(f);
    vec2 t = f - base;
    ivec2 size = ivec2(u_prev_resolution);
    float history = 0.0;
    bool visible = true;
    for (int i = 0; i < 4; ++i) {
        ivec2 o = ivec2(i & 1, i >> 1);
        float w = (o.x == 1 ? t.x : 1.0 - t.x) * (o.y == 1 ? t.y : 1.0 - t.y);
        if (w <= 1e-6) continue;  // a tap of no weight need not be visible (a texel centre hit exactly)
        ivec2 tap = ivec2(base) + o;
        if (any(lessThan(tap, ivec2(0))) || any(greaterThanEqual(tap, size))) {
            visible = false;
            break;
        }
        float d = texelFetch(u_prev_depth, tap, 0).r;
        if (aob_is_background(d) || abs(d - zq) > float(DEPTH_TOLERANCE) * zq) {
            visible = false;
            break;
        }
        history += w * texelFetch(u_history, tap, 0).r;
    }
    if (!visible) {
        out_accessibility = current;
        return;
    }
#if CLAMP
    float lo = current, hi = current;
    for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
            ivec2 n = pix.px + ivec2(dx, dy);
            if (!aob_on_screen(n)) continue;
            if (aob_is_background(texelFetch(u_view_depth, n, 0).r)) continue;
            float a = texelFetch(u_source, n, 0).r;
            lo = min(lo, a);
            hi = max(hi, a);
        }
    }
    history = clamp(history, lo, hi);
#endif
    out_accessibility = mix(history, current, float(ALPHA));
}
