// Bivariate transfer-function widgets (spec section 2; bivar/core/transfer.py
// and profiles.py): point evaluation, support boxes along a segment, band
// features, and the closed-form profile of each widget on a segment piece.
//
// Expects: N_WIDGETS (> 0), WIDGET_TYPES (comma-separated W_* codes, one per
// widget, fixed at compile time so unused branches vanish),
//   uniform vec4 u_wcolor[N_WIDGETS];   // rgb, opacity
//   uniform vec4 u_wregion[N_WIDGETS];  // s_lo, s_hi, g_lo, g_hi (inclusive)
//   uniform vec4 u_wparam[N_WIDGETS];   // gaussian: cs, cg, sigma_s, sigma_g
//                                       // bands: period, phase, h, 0
//                                       // trapezoid, tent: top0, top1, 0, 0
//                                       // ramp: axis (0 s, 1 g), a at lo, slope, lo
// COLOR_RAMP (some widget's colour is piecewise linear in s), N_CRAMP:
//   uniform vec4 u_wramp[N_WIDGETS];    // first knot, knot count (0: the constant colour)
//   uniform float u_cramp_s[N_CRAMP];   // the knots' s, increasing per widget
//   uniform vec4 u_cramp_rgb[N_CRAMP];  // their colours
#include "special.glsl"

// W_BOX, W_GAUSSIAN, W_TRIANGLE, W_SINE, W_TRAPEZOID (also tents), W_RAMP: the
// widget codes, defined by the planner from bivar.plan.planner.WIDGET_CODE
// (the one declaration of them).
#if !defined(W_SINE) || !defined(W_RAMP)
#error "widgets.glsl needs the widget codes W_BOX ... W_RAMP (bivar.plan.program_defines)"
#endif

const int WTYPE[N_WIDGETS] = int[N_WIDGETS](WIDGET_TYPES);

// ---------------------------------------------------------------- points
float band_distance(vec4 p, float s)
{
    float off = s - p.y;
    return abs(off - p.x * floor(off / p.x + 0.5));
}

// a_i(s, g), 0 outside the support box.
float widget_opacity(int i, float s, float g)
{
    vec4 r = u_wregion[i];
    if (!(s >= r.x && s <= r.y && g >= r.z && g <= r.w)) return 0.0;
    float op = u_wcolor[i].a;
    vec4 p = u_wparam[i];
    int type = WTYPE[i];
    if (type == W_GAUSSIAN) {
        float zs = (s - p.x) / p.z, zg = (g - p.y) / p.w;
        return op * exp(-0.5 * zs * zs - 0.5 * zg * zg);
    }
    if (type == W_TRIANGLE) {
        return op * max(0.0, 1.0 - band_distance(p, s) / p.z);
    }
    if (type == W_SINE) {
        float d = band_distance(p, s);
        float c = cos(BV_PI * d / (2.0 * p.z));
        return d < p.z ? op * c * c : 0.0;
    }
    if (type == W_TRAPEZOID) {
        if (s < p.x) return op * (s - r.x) / (p.x - r.x);
        if (s > p.y) return op * (r.y - s) / (r.y - p.y);
        return op;
    }
    if (type == W_RAMP) {
        return max(0.0, p.y + p.z * ((p.x > 0.5 ? g : s) - p.w));
    }
    return op;
}

// ---------------------------------------------------------------- segments
// Parameter interval [lo, hi] of [0, 1] where s = sf + ds t, g = gf + dg t is
// in the widget's box (hi < lo: never).
vec2 region_interval(int i, float sf, float ds, float gf, float dg)
{
    vec4 r = u_wregion[i];
    float lo = 0.0, hi = 1.0;
    if (ds != 0.0) {
        float ta = (r.x - sf) / ds, tb = (r.y - sf) / ds;
        lo = max(lo, min(ta, tb));
        hi = min(hi, max(ta, tb));
    } else if (!(sf >= r.x && sf <= r.y)) {
        return vec2(BV_INF, -BV_INF);
    }
    if (dg != 0.0) {
        float ta = (r.z - gf) / dg, tb = (r.w - gf) / dg;
        lo = max(lo, min(ta, tb));
        hi = min(hi, max(ta, tb));
    } else if (!(gf >= r.z && gf <= r.w)) {
        return vec2(BV_INF, -BV_INF);
    }
    return vec2(lo, hi);
}

// Smallest band feature (peak, band edge, or mid-point between overlapping
// bands) strictly after t, within the widget's interval; 1 if none.
// Features closer than BAND_TEPS after t are skipped: the piece that would
// have that length is merged into the next (an error below 1e-6 of it).
#define BAND_TEPS 1e-6
float band_next_offset(vec4 p, float sf, float ds, float t, float o)
{
    float s = sf + ds * t;
    float z = (s - p.y - o) / p.x;
    float k = ds > 0.0 ? floor(z) + 1.0 : ceil(z) - 1.0;
    float tc = (p.y + o + k * p.x - sf) / ds;
    if (tc <= t + BAND_TEPS) tc = (p.y + o + (k + sign(ds)) * p.x - sf) / ds;
    return tc;
}

float band_next(int i, float sf, float ds, float t, vec2 lohi)
{
    if (ds == 0.0 || t >= lohi.y || lohi.y <= lohi.x) return 1.0;
    vec4 p = u_wparam[i];
    float t0 = max(t, lohi.x);
    float best = band_next_offset(p, sf, ds, t0, 0.0);
    if (p.z < 0.5 * p.x) {
        best = min(best, band_next_offset(p, sf, ds, t0, -p.z));
        best = min(best, band_next_offset(p, sf, ds, t0, p.z));
    } else {
        best = min(best, band_next_offset(p, sf, ds, t0, 0.5 * p.x));
    }
    return best;
}

// Smallest kink of a trapezoid or tent (s = top0, top1) crossed strictly
// after t; 1 if none (the region's own ends are region crossings).
float kink_next(int i, float sf, float ds, float t)
{
    if (ds == 0.0) return 1.0;
    vec4 p = u_wparam[i];
    float best = 1.0;
    float ta = (p.x - sf) / ds, tb = (p.y - sf) / ds;
    if (ta > t) best = min(best, ta);
    if (tb > t) best = min(best, tb);
    return best;
}

// ---------------------------------------------------------------- colour
#ifdef COLOR_RAMP
bool has_ramp(int i) { return u_wramp[i].y > 0.5; }

// The widget's colour at s: its ramp, linear between knots and clamped at the ends.
vec3 widget_color(int i, float s)
{
    vec4 R = u_wramp[i];
    if (R.y < 0.5) return u_wcolor[i].rgb;
    int first = int(R.x), count = int(R.y);
    vec3 c = u_cramp_rgb[first].rgb;
    for (int k = 0; k < N_CRAMP - 1; ++k) {
        if (k >= count - 1) break;
        float a = u_cramp_s[first + k], b = u_cramp_s[first + k + 1];
        if (s > a) c = mix(u_cramp_rgb[first + k].rgb, u_cramp_rgb[first + k + 1].rgb, clamp((s - a) / (b - a), 0.0, 1.0));
    }
    return c;
}

// Smallest crossing of a colour knot strictly after t and inside (lohi.x, lohi.y), the widget's
// interval (the knots the planner's piece bound counts); 1 if none.
float ramp_next(int i, float sf, float ds, float t, vec2 lohi)
{
    vec4 R = u_wramp[i];
    if (ds == 0.0 || R.y < 0.5) return 1.0;
    int first = int(R.x), count = int(R.y);
    float best = 1.0;
    for (int k = 0; k < N_CRAMP; ++k) {
        if (k >= count) break;
        float tc = (u_cramp_s[first + k] - sf) / ds;
        if (tc > t && tc > lohi.x && tc < lohi.y) best = min(best, tc);
    }
    return best;
}
#else
bool has_ramp(int i) { return false; }
vec3 widget_color(int i, float s) { return u_wcolor[i].rgb; }
float ramp_next(int i, float sf, float ds, float t, vec2 lohi) { return 1.0; }
#endif

// ---------------------------------------------------------------- pieces
// Gaussian along the whole segment: a(t) = op exp(-((us t + vs)^2 + (ug t + vg)^2)/2)
// = op exp(-(A t + B)^2 - c) (profiles.GaussianProfile).
struct Gauss { float us, vs, ug, vg, A, B, c; };

Gauss gauss_setup(int i, float sf, float ds, float gf, float dg)
{
    vec4 p = u_wparam[i];
    Gauss G;
    G.us = ds / p.z; G.vs = (sf - p.x) / p.z;
    G.ug = dg / p.w; G.vg = (gf - p.y) / p.w;
    float speed2 = G.us * G.us + G.ug * G.ug;
    if (speed2 > 0.0) {
        G.A = sqrt(0.5 * speed2);
        G.B = (G.us * G.vs + G.ug * G.vg) / sqrt(2.0 * speed2);
        float cross = G.us * G.vg - G.ug * G.vs;
        G.c = cross * cross / (2.0 * speed2);
    } else {
        G.A = 0.0; G.B = 0.0; G.c = 0.5 * (G.vs * G.vs + G.vg * G.vg);
    }
    return G;
}

float gauss_exponent(Gauss G, float t)
{
    float zs = G.us * t + G.vs, zg = G.ug * t + G.vg;
    return 0.5 * (zs * zs + zg * zg);
}

// int_ta^tb exp(-(A t + B)^2 - c) dt (times the opacity by the caller).
const float GL8_X[4] = float[4](0.1834346424956498, 0.5255324099163290, 0.7966664774136267, 0.9602898564975363);
const float GL8_W[4] = float[4](0.3626837833783620, 0.3137066458778873, 0.2223810344533745, 0.1012285362903763);

float gauss_integral(Gauss G, float ta, float tb)
{
    float x0 = G.A * ta + G.B, x1 = G.A * tb + G.B;
    float span = G.A * (tb - ta);
    if (span < 0.5 && span * abs(x0 + x1) < 4.0) {
        // Short in x, small change of the exponent: 8-point Gauss-Legendre
        // on the integrand itself (also covers A -> 0).
        float m = 0.5 * (ta + tb), h = 0.5 * (tb - ta), acc = 0.0;
        for (int k = 0; k < 4; ++k) {
            acc += GL8_W[k] * (exp(-gauss_exponent(G, m - h * GL8_X[k])) + exp(-gauss_exponent(G, m + h * GL8_X[k])));
        }
        return h * acc;
    }
    if (x0 >= 0.0 || x1 <= 0.0) {
        // Same sign: scaled erfc, no underflow and no cancellation in the tails.
        float near = x0 >= 0.0 ? x0 : -x1, far = x0 >= 0.0 ? x1 : -x0;
        return BV_SQRT_PI_2 / G.A * (exp(-G.c - near * near) * erfcx_pos(near)
                                    - exp(-G.c - far * far) * erfcx_pos(far));
    }
    return BV_SQRT_PI_2 / G.A * exp(-G.c) * (bv_erf(x1) - bv_erf(x0));
}

// One widget's profile on one piece (the band is picked at the piece's middle).
//   box:      a(t) = x
//   triangle: a(t) = x max(0, 1 - (y + z t))        y = side (sf - peak)/h, z = side ds/h
//   sine:     a(t) = x (1 + cos(y + z t)) / 2       y = pi (sf - peak)/h, z = pi ds/h
//   gaussian: x = opacity, shape in Gauss
//   trapezoid, tent, ramp: a(t) = max(0, y + z t)  (one line between kinks)
// positive: the profile can be > 0 on the piece (profiles.*.positive).
struct Prof { float x, y, z; bool positive; };

Prof piece_profile(int i, float sf, float ds, float gf, float dg, float tm)
{
    Prof P;
    float op = u_wcolor[i].a;
    P.x = op; P.y = 0.0; P.z = 0.0; P.positive = op > 0.0;
    int type = WTYPE[i];
    if (type == W_TRIANGLE || type == W_SINE) {
        vec4 p = u_wparam[i];
        float s_mid = sf + ds * tm;
        float off = s_mid - p.y;
        float peak = p.y + p.x * floor(off / p.x + 0.5);
        bool inside = abs(s_mid - peak) < p.z;
        if (type == W_TRIANGLE) {
            float side = s_mid >= peak ? 1.0 : -1.0;
            P.x = inside ? op : 0.0;
            P.y = side * (sf - peak) / p.z;
            P.z = side * ds / p.z;
            P.positive = inside && op > 0.0;
        } else {
            P.x = inside ? op : 0.0;
            P.y = BV_PI * (sf - peak) / p.z;
            P.z = BV_PI * ds / p.z;
            P.positive = inside && op > 0.0;
        }
    }
    if (type == W_TRAPEZOID) {
        // a(t) = slope (s(t) - foot) on a flank (exactly 0 at its foot), op on the top.
        vec4 p = u_wparam[i], r = u_wregion[i];
        float s_mid = sf + ds * tm;
        bool rising = s_mid < p.x, falling = s_mid > p.y;
        float foot = rising ? r.x : r.y;
        float slope = rising ? op / (p.x - r.x) : -op / (r.y - p.y);
        P.y = (rising || falling) ? slope * (sf - foot) : op;
        P.z = (rising || falling) ? slope * ds : 0.0;
    }
    if (type == W_RAMP) {
        vec4 p = u_wparam[i];
        bool along_g = p.x > 0.5;
        P.y = p.y + p.z * ((along_g ? gf : sf) - p.w);
        P.z = p.z * (along_g ? dg : ds);
        P.positive = op > 0.0 && (P.y != 0.0 || P.z != 0.0);
    }
    return P;
}

float prof_value(int i, Prof P, Gauss G, float t)
{
    int type = WTYPE[i];
    if (type == W_TRIANGLE) return P.x * max(0.0, 1.0 - (P.y + P.z * t));
    if (type == W_SINE) return 0.5 * P.x * (1.0 + cos(P.y + P.z * t));
    if (type == W_GAUSSIAN) return P.x * exp(-gauss_exponent(G, t));
    if (type == W_TRAPEZOID || type == W_RAMP) return max(0.0, P.y + P.z * t);
    return P.x;
}

float prof_integral(int i, Prof P, Gauss G, float ta, float tb)
{
    int type = WTYPE[i];
    float L = tb - ta;
    if (type == W_TRIANGLE || type == W_TRAPEZOID || type == W_RAMP) {
        return 0.5 * (prof_value(i, P, G, ta) + prof_value(i, P, G, tb)) * L;
    }
    if (type == W_SINE) {
        float hw = 0.5 * P.z * L;
        float sinc = abs(hw) < 1e-3 ? 1.0 - hw * hw / 6.0 : sin(hw) / hw;
        return 0.5 * P.x * (L + L * cos(P.y + P.z * 0.5 * (ta + tb)) * sinc);
    }
    if (type == W_GAUSSIAN) return P.x * gauss_integral(G, ta, tb);
    return P.x * L;
}

bool widget_is_linear(int i)
{
    return WTYPE[i] == W_BOX || WTYPE[i] == W_TRIANGLE || WTYPE[i] == W_TRAPEZOID || WTYPE[i] == W_RAMP;
}
