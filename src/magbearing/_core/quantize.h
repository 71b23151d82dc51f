/* The converter's quantizer, inlined into the engines' loops (engine.c defines the
 * exported mb_quantize with it). bits <= 0: ideal, the value passes unchanged. */
#ifndef MB_QUANTIZE_H
#define MB_QUANTIZE_H
#include <math.h>

static inline __attribute__((always_inline)) double mb_quantize_inline(double v, int bits,
                                                                        double lo, double hi)
{
    if (bits <= 0) return v;
    double levels = ldexp(1.0, bits);
    double q = (hi - lo) / levels;
    double code = floor((v - lo) / q + 0.5);
    if (!(code >= 0.0)) code = 0.0;          /* also maps NaN to the lowest code */
    if (code > levels - 1.0) code = levels - 1.0;
    return lo + code * q;
}

#endif
