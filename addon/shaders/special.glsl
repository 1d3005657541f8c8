// Error-function family in float32 (mirrors bivar/core/special.py at float
// precision). Needs nothing from the interface.
//
// erfcx_pos: Numerical Recipes' erfcc Chebyshev fit written as the scaled
// function: exp(x^2) erfc(x) = t exp(P(t)), t = 1/(1 + x/2); fractional
// error < 1.2e-7 for every x >= 0, no overflow, ~1/(sqrt(pi) x) for large x.

const float BV_PI = 3.14159265358979;
const float BV_SQRT_PI_2 = 0.886226925452758;   // sqrt(pi) / 2
const float BV_INF = 1.0 / 0.0;

float erfcx_pos(float x)
{
    float t = 1.0 / (1.0 + 0.5 * x);
    float p = -1.26551223 + t * (1.00002368 + t * (0.37409196 + t * (0.09678418
            + t * (-0.18628806 + t * (0.27886807 + t * (-1.13520398 + t * (1.48851587
            + t * (-0.82215223 + t * 0.17087277))))))));
    return t * exp(p);
}

// erf with full relative precision near 0 (Taylor series below |x| = 0.5).
float bv_erf(float x)
{
    float ax = abs(x);
    if (ax < 0.5) {
        float x2 = x * x;
        // 2/sqrt(pi) (x - x^3/3 + x^5/10 - x^7/42 + x^9/216 - x^11/1320)
        return 1.1283791670955126 * x * (1.0 + x2 * (-1.0 / 3.0 + x2 * (0.1 + x2 * (-1.0 / 42.0
               + x2 * (1.0 / 216.0 + x2 * (-1.0 / 1320.0))))));
    }
    float e = exp(-ax * ax) * erfcx_pos(ax);
    return sign(x) * (1.0 - e);
}

// 1 - exp(-x) for x >= 0 without the loss of relative precision near 0.
float one_minus_exp(float x)
{
    if (x < 1e-3) {
        return x * (1.0 - x * (0.5 - x * (1.0 / 6.0 - x * (1.0 / 24.0))));
    }
    return 1.0 - exp(-x);
}
