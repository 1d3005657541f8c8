// Optical depth and colour of one ray segment (spec sections 2, 4, 5), the
// float32 port of bivar/core/integrate.py:
//   integrate_segment(D, sf, gf, sb, gb, out tau, out rgb)
// Variants (exactly one mode):
//   MODE_ANALYTIC  pieces split at every region crossing, band feature and kink;
//                  per piece: one lit widget (weighted emission) -> c (1 - e^-tau);
//                  only linear profiles (box, triangle, trapezoid/tent, ramp) -> F/B ramp weights (table);
//                  otherwise composite Gauss-Legendre on the closed-form tau(t).
//   MODE_APPROX    u_n_parts equal parts, sigma and q linear in each (F/B table); with
//                  APPROX_ERROR each segment takes its own count from an a-priori bound
//                  (approx_parts, the rule of bivar.core.integrate.approx_parts).
//   MODE_1D        the 1D transfer function, pieces split at its knots.
// EMISSION_PAPER selects q = c [a > 0] (default: q = c a).
// COLOR_RAMP: colours piecewise linear in s (pieces also end at their knots); a piece that one
// linear widget with a ramp lights (weighted emission) takes the 1D weights of a linear colour
// on a linear extinction (RAMP_SINGLE, `linear_emission`); several lit widgets with a ramp take
// the quadrature (the planner defines PIECE_QUADRATURE then).
// PIECE_RAMP / PIECE_QUADRATURE compile the branches for pieces that several
// widgets share or that paper emission needs; the backend defines them only
// when the transfer function can produce such pieces. On a SIMD rasterizer
// (llvmpipe) a branch that no fragment takes still costs its masked
// execution, so leaving it out is what makes simple transfer functions fast.
// Expects: uniform float u_unit; MODE_APPROX: uniform int u_n_parts; APPROX_ERROR: uniform vec4
// u_approx (eps, w_sigma, w_q: bivar.core.integrate.approx_budget), u_wapprox[N_WIDGETS] (c_max,
// colour slope, colour curvature: approx_widget_rows);
// MODE_1D: N_KNOTS, uniform float u_knot_s[N_KNOTS], uniform vec4 u_knot_rgba[N_KNOTS].
// Analytic / approx: bool widget_on(int i), false for widgets whose support
// box misses the current cell's (s, g) box (the per-cell culling mask), so
// that a fragment only evaluates the widgets its cell can see.
#if (defined(MODE_APPROX) || defined(MODE_1D)) && !defined(NEEDS_FB_TABLE)
#error "approx and 1d modes need the F/B table: define NEEDS_FB_TABLE, FB_N, FB_K"
#endif
#include "special.glsl"
#include "ramp.glsl"

#ifndef MAX_PIECES
#define MAX_PIECES 64      // analytic pieces per segment: the planner defines a bound on every
#endif                     // segment of the frame (bivar.plan.planner.max_pieces), so none is cut
#ifndef MAX_PARTS
#define MAX_PARTS 64       // approx parts per segment (the planner defines it >= u_n_parts)
#endif
#define TAU_CUT 18.0       // quadrature stops where the piece is this opaque (e^-18 = 1.5e-8)
#define QUAD_MAX 8         // composite Gauss-Legendre: at most this many sub-intervals,
#ifndef QUAD_RATE          // about QUAD_RATE per unit of optical depth or of profile shape
#define QUAD_RATE 1.0
#endif
#ifndef QUAD_HALF          // 2 QUAD_HALF nodes per sub-interval (2 or 4)
#define QUAD_HALF 2
#endif
#if QUAD_HALF == 4
const float QUAD_X[4] = float[4](0.1834346424956498, 0.5255324099163290, 0.7966664774136267, 0.9602898564975363);
const float QUAD_W[4] = float[4](0.3626837833783620, 0.3137066458778873, 0.2223810344533745, 0.1012285362903763);
#else
const float QUAD_X[2] = float[2](0.3399810435848563, 0.8611363115940526);
const float QUAD_W[2] = float[2](0.6521451548625461, 0.3478548451374538);
#endif

#if defined(MODE_ANALYTIC) || defined(MODE_APPROX)
#include "widgets.glsl"
#endif

#ifdef NEEDS_FB_TABLE
// Colour weights (E_f, E_b) of a unit piece whose optical thickness goes linearly from a to b and
// whose colour goes linearly from c_f to c_b: C = c_f E_f + c_b E_b, E_f = int (1 - x) sigma e^-phi dx,
// E_b = int x sigma e^-phi dx (bivar.core.integrate.emission_weights). By parts E_f = 1 - (F + B),
// E_b = F + B - e^-tau, which cancel on thin pieces (all digits lost below tau ~ 1e-7 in float32):
// there 4-point Gauss-Legendre of the integrals themselves (< 6e-7 relative up to 0.5).
vec2 linear_emission(float a, float b)
{
    if (max(a, b) <= 0.5) {
        const vec4 X = vec4(0.0694318442, 0.3300094782, 0.6699905218, 0.9305681558);
        const vec4 W = vec4(0.1739274226, 0.3260725774, 0.3260725774, 0.1739274226);
        vec4 weight = W * (a * (1.0 - X) + b * X) * exp(-(a * (X * (1.0 - 0.5 * X)) + b * (0.5 * X * X)));
        return vec2(dot(1.0 - X, weight), dot(X, weight));
    }
    vec2 FB = ramp_weights(a, b);
    float mean = FB.x + FB.y;
    return max(vec2(1.0 - mean, mean - exp(-0.5 * (a + b))), 0.0);
}
#endif

#ifdef MODE_ANALYTIC
// Optical depth (per unit density) from t0 to t of all lit widgets.
float depth_to(Prof P[N_WIDGETS], Gauss G[N_WIDGETS], float scale[N_WIDGETS], float t0, float t)
{
    float acc = 0.0;
    for (int i = 0; i < N_WIDGETS; ++i) {
        if (scale[i] > 0.0) acc += scale[i] * prof_integral(i, P[i], G[i], t0, t);
    }
    return acc;
}

#if !defined(EMISSION_PAPER) && defined(WIDGET_MASK)
// A cell that only one widget can light (its mask has one bit: most cells of
// a typical transfer function). With weighted emission C = c (1 - e^-tau)
// over the whole segment, so only that widget's pieces are visited, for tau.
// Measured on llvmpipe, interleaved in one process: Blunt Fin 512x512 sample
// view 1508 -> 1190 ms, LOx 309 -> 248 ms.
bool single_widget(float D, float sf, float gf, float sb, float gb, out float tau_total, out vec3 rgb)
{
    tau_total = 0.0;
    rgb = vec3(0.0);
    if (v_mask == 0 || (v_mask & (v_mask - 1)) != 0) return false;
    int i = int(round(log2(float(v_mask))));
    if (has_ramp(i)) return false;   // c (1 - e^-tau) needs a constant colour
    float ds = sb - sf, dg = gb - gf;
    vec2 lohi = region_interval(i, sf, ds, gf, dg);
    if (!(lohi.y > lohi.x)) return true;
    int type = WTYPE[i];
    Gauss G;
    if (type == W_GAUSSIAN) G = gauss_setup(i, sf, ds, gf, dg);
    float t = lohi.x;
    for (int it = 0; it < MAX_PIECES; ++it) {
        float tn = lohi.y;
        if (type == W_TRIANGLE || type == W_SINE) tn = min(tn, band_next(i, sf, ds, t, lohi));
        if (type == W_TRAPEZOID) tn = min(tn, kink_next(i, sf, ds, t));
        Prof P = piece_profile(i, sf, ds, gf, dg, 0.5 * (t + tn));
        if (P.positive) tau_total += prof_integral(i, P, G, t, tn);
        t = tn;
        if (t >= lohi.y) break;
    }
    tau_total = max(tau_total * (D / u_unit), 0.0);
    rgb = u_wcolor[i].rgb * one_minus_exp(tau_total);
    return true;
}
#endif

void integrate_segment(float D, float sf, float gf, float sb, float gb, out float tau_total, out vec3 rgb)
{
#if !defined(EMISSION_PAPER) && defined(WIDGET_MASK)
    if (single_widget(D, sf, gf, sb, gb, tau_total, rgb)) return;
#endif
    float ds = sb - sf, dg = gb - gf;
    float density = D / u_unit;
    vec2 lohi[N_WIDGETS];
    Gauss G[N_WIDGETS];
    for (int i = 0; i < N_WIDGETS; ++i) {
        lohi[i] = vec2(BV_INF, -BV_INF);
        if (widget_on(i)) {
            lohi[i] = region_interval(i, sf, ds, gf, dg);
            if (WTYPE[i] == W_GAUSSIAN) G[i] = gauss_setup(i, sf, ds, gf, dg);
        }
    }
    rgb = vec3(0.0);
    tau_total = 0.0;
    float T = 1.0;
    float t = 0.0;
    for (int it = 0; it < MAX_PIECES; ++it) {
        // Next breakpoint: region crossings and band features after t.
        float tn = 1.0;
        for (int i = 0; i < N_WIDGETS; ++i) {
            if (lohi[i].y > lohi[i].x) {
                if (lohi[i].x > t) tn = min(tn, lohi[i].x);
                if (lohi[i].y > t) tn = min(tn, lohi[i].y);
                if (WTYPE[i] == W_TRIANGLE || WTYPE[i] == W_SINE) tn = min(tn, band_next(i, sf, ds, t, lohi[i]));
                if (WTYPE[i] == W_TRAPEZOID) tn = min(tn, kink_next(i, sf, ds, t));
                tn = min(tn, ramp_next(i, sf, ds, t, lohi[i]));
            }
        }
        if (it == MAX_PIECES - 1) tn = 1.0;   // never reached: MAX_PIECES bounds the frame's segments
        float t0 = t, t1 = tn, tm = 0.5 * (t0 + t1), dt = t1 - t0;
        t = tn;

        Prof P[N_WIDGETS];
        float scale[N_WIDGETS];
        float tau = 0.0;
        int n_lit = 0;
        bool linear = true, ramped = false;
        for (int i = 0; i < N_WIDGETS; ++i) {
            bool lit = lohi[i].x <= tm && tm <= lohi[i].y;
            if (lit) {
                P[i] = piece_profile(i, sf, ds, gf, dg, tm);
                lit = P[i].positive;
            }
            scale[i] = lit ? density : 0.0;
            if (lit) {
                tau += density * prof_integral(i, P[i], G[i], t0, t1);
                n_lit += 1;
                linear = linear && widget_is_linear(i);
                ramped = ramped || has_ramp(i);
            }
        }
        tau = max(tau, 0.0);
        vec3 C = vec3(0.0);
        if (n_lit == 0 || dt <= 0.0) {
            // nothing on this piece
#ifndef EMISSION_PAPER
        } else if (n_lit == 1 && !ramped) {
            for (int i = 0; i < N_WIDGETS; ++i) {
                if (scale[i] > 0.0) C = u_wcolor[i].rgb * one_minus_exp(tau);
            }
#ifdef RAMP_SINGLE
        } else if (n_lit == 1 && linear) {
            for (int i = 0; i < N_WIDGETS; ++i) {
                if (scale[i] > 0.0) {
                    vec2 E = linear_emission(scale[i] * prof_value(i, P[i], G[i], t0) * dt,
                                             scale[i] * prof_value(i, P[i], G[i], t1) * dt);
                    C = widget_color(i, sf + ds * t0) * E.x + widget_color(i, sf + ds * t1) * E.y;
                }
            }
#endif
#endif
#ifdef PIECE_RAMP
#ifdef EMISSION_PAPER
        } else if (linear) {
#else
        } else if (linear && !ramped) {
#endif
            float af = 0.0, ab = 0.0;
            vec3 cf = vec3(0.0), cb = vec3(0.0), clf = vec3(0.0), clb = vec3(0.0);
            for (int i = 0; i < N_WIDGETS; ++i) {
                if (scale[i] > 0.0) {
                    float vf = scale[i] * prof_value(i, P[i], G[i], t0);
                    float vb = scale[i] * prof_value(i, P[i], G[i], t1);
                    af += vf; ab += vb;
                    cf += vf * u_wcolor[i].rgb; cb += vb * u_wcolor[i].rgb;
                    // paper emission: the lit colours at the piece's ends (linear in between)
                    clf += scale[i] * widget_color(i, sf + ds * t0);
                    clb += scale[i] * widget_color(i, sf + ds * t1);
                }
            }
#ifdef NEEDS_FB_TABLE
            vec2 FB = ramp_weights(af * dt, ab * dt);
#ifdef EMISSION_PAPER
            C = dt * (clf * FB.x + clb * FB.y);
#else
            C = dt * (cf * FB.x + cb * FB.y);
#endif
#endif
#endif
#ifdef PIECE_QUADRATURE
        } else {
            // Composite 8-point Gauss-Legendre on the exact tau(t); past optical
            // depth TAU_CUT nothing more shows, so the interval ends there.
            float end = t1, tau_end = tau;
            if (tau > TAU_CUT) {
                float a = t0, b = t1;
                for (int k = 0; k < 24; ++k) {
                    float m = 0.5 * (a + b);
                    if (depth_to(P, G, scale, t0, m) >= TAU_CUT) b = m; else a = m;
                }
                end = b; tau_end = TAU_CUT;
            }
            float shape = 0.0;
            for (int i = 0; i < N_WIDGETS; ++i) {
                if (scale[i] > 0.0) {
                    if (WTYPE[i] == W_GAUSSIAN) shape = max(shape, G[i].A * (end - t0));
                    if (WTYPE[i] == W_SINE) shape = max(shape, abs(P[i].z) * (end - t0) / BV_PI);
                }
            }
            int K = clamp(int(ceil(QUAD_RATE * max(tau_end, shape))), 1, QUAD_MAX);
            float h = 0.5 * (end - t0) / float(K);
            for (int k = 0; k < QUAD_MAX; ++k) {
                if (k >= K) break;
                float m = t0 + (2.0 * float(k) + 1.0) * h;
                for (int n = 0; n < 2 * QUAD_HALF; ++n) {
                    int j = n < QUAD_HALF ? n : n - QUAD_HALF;
                    float tq = m + h * (n < QUAD_HALF ? -QUAD_X[j] : QUAD_X[j]);
                    float through = (h * QUAD_W[j]) * exp(-depth_to(P, G, scale, t0, tq));
                    for (int i = 0; i < N_WIDGETS; ++i) {
                        if (scale[i] > 0.0) {
#ifdef EMISSION_PAPER
                            C += (scale[i] * through) * widget_color(i, sf + ds * tq);
#else
                            C += (scale[i] * prof_value(i, P[i], G[i], tq) * through) * widget_color(i, sf + ds * tq);
#endif
                        }
                    }
                }
            }
#endif
        }
        rgb += T * C;
        T *= exp(-tau);
        tau_total += tau;
        if (t >= 1.0) break;
    }
}
#endif // MODE_ANALYTIC

#ifdef MODE_APPROX
void sample_tf(float s, float g, out float sigma, out vec3 q)
{
    sigma = 0.0;
    q = vec3(0.0);
    for (int i = 0; i < N_WIDGETS; ++i) {   // (no `continue`: see rays_walk.glsl's plane loop)
        if (widget_on(i)) {
            float a = widget_opacity(i, s, g);
            sigma += a;
#ifdef EMISSION_PAPER
            q += (a > 0.0 ? 1.0 : 0.0) * widget_color(i, s);
#else
            q += a * widget_color(i, s);
#endif
        }
    }
}

#ifdef APPROX_ERROR
// How many of phase + offset + k period lie in (lo, hi].
float band_crossings(vec4 p, float lo, float hi, float offset)
{
    return floor((hi - p.y - offset) / p.x) - floor((lo - p.y - offset) / p.x);
}

// The parts that keep this segment within its share of the pixel's error bound: per widget the
// total variation K of the opacity's slope along t (curvature, kinks) and its jumps J bound the
// linear interpolant's L1 error by K / 8n^2 + J / 2n; the emission adds its colour ramp's terms.
// Summed with the weights of u_approx, n = ceil(max(sqrt(K / 4 eps), J / eps)), at most MAX_PARTS.
// The same rule, term for term, as bivar.core.integrate.approx_parts (which derives it).
int approx_parts(float sf, float gf, float sb, float gb)
{
    float ds = sb - sf, dg = gb - gf, ads = abs(ds);
    float curve = 0.0, jumps = 0.0;
    for (int i = 0; i < N_WIDGETS; ++i) {
        float op = u_wcolor[i].a;
        if (widget_on(i) && op > 0.0) {   // (no `continue`: see rays_walk.glsl's plane loop)
            vec2 lohi = region_interval(i, sf, ds, gf, dg);
            if (lohi.y > lohi.x) {
                vec4 r = u_wregion[i], p = u_wparam[i];
                int type = WTYPE[i];
                float span = lohi.y - lohi.x;
                float s0 = sf + ds * lohi.x, s1 = sf + ds * lohi.y;
                float s_lo = min(s0, s1), s_hi = max(s0, s1);
                bool enter = lohi.x > 0.0, leave = lohi.y < 1.0;
                // the opacity just inside the box where the segment crosses its edge
                float jump = 0.0;
                if (enter) jump += widget_opacity(i, clamp(s0, r.x, r.y), clamp(gf + dg * lohi.x, r.z, r.w));
                if (leave) jump += widget_opacity(i, clamp(s1, r.x, r.y), clamp(gf + dg * lohi.y, r.z, r.w));
                float crossings = float(enter) + float(leave);
                float kinks = 0.0, slope = 0.0, vary = 0.0, edges = 0.0;
                if (type == W_GAUSSIAN) {
                    float zs0 = (sf - p.x) / p.z, zs1 = ds / p.z, zg0 = (gf - p.y) / p.w, zg1 = dg / p.w;
                    float quad = 0.5 * (zs1 * zs1 + zg1 * zg1), lin = zs0 * zs1 + zg0 * zg1;
                    float least = 0.5 * (zs0 * zs0 + zg0 * zg0) - (quad > 0.0 ? lin * lin / (4.0 * quad) : 0.0);
                    float peak = op * exp(-max(least, 0.0)), root = sqrt(2.0 * quad);
                    kinks = peak * min(4.0 * 0.6065306597 * root, 2.0 * quad * span);
                    slope = peak * root * 0.6065306597;
                    vary = 2.0 * peak;
                } else if (type == W_TRIANGLE || type == W_SINE) {
                    float peaks = band_crossings(p, s_lo, s_hi, 0.0);
                    bool narrow = p.z < 0.5 * p.x;
                    float others = narrow ? band_crossings(p, s_lo, s_hi, -p.z) + band_crossings(p, s_lo, s_hi, p.z)
                                          : band_crossings(p, s_lo, s_hi, 0.5 * p.x);
                    if (narrow) edges = others;
                    if (type == W_TRIANGLE) {
                        slope = op * ads / p.z;
                        kinks = slope * (2.0 * peaks + (narrow ? others : 2.0 * others));
                    } else {
                        slope = op * BV_PI * ads / (2.0 * p.z);
                        kinks = op * BV_PI * BV_PI * ds * ds / (2.0 * p.z * p.z) * span;
                        if (p.z > 0.5 * p.x) kinks += others * op * BV_PI * ads * sin(BV_PI * p.x / (2.0 * p.z)) / p.z;
                    }
                    vary = op * (peaks + others + 1.0);
                } else if (type == W_TRAPEZOID) {
                    float w0 = p.x - r.x, w1 = r.y - p.y;
                    if (w0 > 0.0) {
                        kinks += (float(s_lo <= r.x && r.x <= s_hi) + float(s_lo <= p.x && p.x <= s_hi)) * (op * ads / w0);
                    }
                    if (w1 > 0.0) {
                        kinks += (float(s_lo <= p.y && p.y <= s_hi) + float(s_lo <= r.y && r.y <= s_hi)) * (op * ads / w1);
                    }
                    float narrowest = w0 > 0.0 ? (w1 > 0.0 ? min(w0, w1) : w0) : w1;
                    slope = narrowest > 0.0 ? op * ads / narrowest : 0.0;
                    vary = 2.0 * op;
                } else if (type == W_RAMP) {
                    slope = abs(p.z * (p.x > 0.5 ? dg : ds));
                    vary = slope * span;
                }
                kinks += crossings * slope;
                vec4 c = u_wapprox[i];   // c_max, colour slope, colour curvature (per unit s)
#ifdef EMISSION_PAPER
                float support = crossings + edges;
                float q_kinks = ads * (c.z + c.y * support), q_jumps = c.x * support;
#else
                float q_kinks = c.x * kinks + op * c.z * ads + c.y * ads * (2.0 * vary + jump);
                float q_jumps = c.x * jump;
#endif
                curve += u_approx.y * kinks + u_approx.z * q_kinks;
                jumps += u_approx.y * jump + u_approx.z * q_jumps;
            }
        }
    }
    float need = ceil(max(sqrt(curve / (4.0 * u_approx.x)), jumps / u_approx.x));
    return need < float(MAX_PARTS) ? max(int(need), 1) : MAX_PARTS;
}
#endif

void integrate_segment(float D, float sf, float gf, float sb, float gb, out float tau_total, out vec3 rgb)
{
#ifdef APPROX_ERROR
    int n = approx_parts(sf, gf, sb, gb);
#else
    int n = clamp(u_n_parts, 1, MAX_PARTS);
#endif
    float part = D / float(n) / u_unit;
#if !defined(EMISSION_PAPER) && defined(WIDGET_MASK)
    // One widget lights the cell: q = c sigma, and for sigma linear on a part
    // int q e^-tau = c (1 - e^-tau_part) exactly, so the segment is
    // c (1 - e^-tau) with tau the trapezoid sum: no F/B fetch, one exp
    // (Blunt Fin 512x512, N = 10: 2108 -> 1046 ms; N = 4: 1075 -> 588 ms).
    if (v_mask != 0 && (v_mask & (v_mask - 1)) == 0 && !has_ramp(int(round(log2(float(v_mask)))))) {
        int i = int(round(log2(float(v_mask))));
        float acc = 0.5 * (widget_opacity(i, sf, gf) + widget_opacity(i, sb, gb));
        for (int k = 1; k < MAX_PARTS; ++k) {
            if (k >= n) break;
            float t = float(k) / float(n);
            acc += widget_opacity(i, sf + (sb - sf) * t, gf + (gb - gf) * t);
        }
        tau_total = acc * part;
        rgb = u_wcolor[i].rgb * one_minus_exp(tau_total);
        return;
    }
#endif
    float sig0, sig1;
    vec3 q0, q1;
    sample_tf(sf, gf, sig0, q0);
    rgb = vec3(0.0);
    tau_total = 0.0;
    float T = 1.0;
    for (int k = 1; k <= MAX_PARTS; ++k) {
        if (k > n) break;
        float t = float(k) / float(n);
        sample_tf(sf + (sb - sf) * t, gf + (gb - gf) * t, sig1, q1);
        float a = sig0 * part, b = sig1 * part;
        if (a > 0.0 || b > 0.0) {
            vec2 FB = ramp_weights(a, b);
            float ptau = 0.5 * (a + b);
            rgb += T * part * (q0 * FB.x + q1 * FB.y);
            T *= exp(-ptau);
            tau_total += ptau;
        }
        sig0 = sig1; q0 = q1;
    }
}
#endif // MODE_APPROX

#ifdef MODE_1D
// The transfer function at s, approached from below (left limit) or from
// above. Knots that are equal in float32 (a step written as two knots closer
// than rounding) make the two limits differ; elsewhere they agree.
vec4 sample_1d(float s, bool from_below)
{
    vec4 out_v = u_knot_rgba[0];
    for (int k = 0; k < N_KNOTS - 1; ++k) {
        bool past = from_below ? s > u_knot_s[k] : s >= u_knot_s[k];
        if (past) {
            float w = u_knot_s[k + 1] - u_knot_s[k];
            float f = w > 0.0 ? clamp((s - u_knot_s[k]) / w, 0.0, 1.0) : 1.0;
            out_v = mix(u_knot_rgba[k], u_knot_rgba[k + 1], f);
        }
    }
    return out_v;
}

void piece_1d(float D, vec4 front, vec4 back, float t0, float t1, inout float T, inout float tau_total, inout vec3 rgb)
{
    float thick = (t1 - t0) * D / u_unit;
    float a = front.a * thick, b = back.a * thick;
    if (!(a > 0.0 || b > 0.0)) return;
    float ptau = 0.5 * (a + b);
    vec2 E = linear_emission(a, b);   // C = front.rgb E_f + back.rgb E_b
    rgb += T * (front.rgb * E.x + back.rgb * E.y);
    T *= exp(-ptau);
    tau_total += ptau;
}

// Pieces between the knots the segment crosses, in the direction of ds; at a
// crossing the value is the knot's. Knots whose crossings round to the same t
// (closer than float32 resolves: a step in the transfer function) end the
// piece at the first of them crossed and start the next at the last, so a
// step is never skipped. One piece per loop iteration, so the piece's table
// fetch and exponentials appear once in the program: on a SIMD rasterizer
// (llvmpipe) every inlined copy costs all lanes whenever one needs it.
void integrate_segment(float D, float sf, float gf, float sb, float gb, out float tau_total, out vec3 rgb)
{
    float ds = sb - sf;
    bool up = ds > 0.0, down = ds < 0.0;
    float inv = ds != 0.0 ? 1.0 / ds : 0.0;
    rgb = vec3(0.0);
    tau_total = 0.0;
    float T = 1.0;
    float t = 0.0;
    vec4 front = sample_1d(sf, down);    // the side the segment moves into
    vec4 end = sample_1d(sb, up);        // the side it arrives from
    for (int it = 0; it <= N_KNOTS; ++it) {
        float tn = 1.0;
        vec4 reach = end, leave = end;   // the value the piece ends with, the next one starts with
        for (int j = 0; j < N_KNOTS; ++j) {
            float tc = (u_knot_s[j] - sf) * inv;
            if (tc > t && tc < 1.0 && tc <= tn) {
                // tc is monotone in j: a tie is the next knot in the direction of travel
                bool first = tc < tn;
                if (first || !up) reach = u_knot_rgba[j];
                if (first || up) leave = u_knot_rgba[j];
                tn = tc;
            }
        }
        piece_1d(D, front, reach, t, tn, T, tau_total, rgb);
        front = leave;
        t = tn;
        if (t >= 1.0) break;
    }
}
#endif // MODE_1D
