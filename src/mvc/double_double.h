/* Double-double arithmetic: a value as the unevaluated sum hi + lo of two
 * doubles, |lo| <= ulp(hi) / 2, about 106 bits (Dekker 1971; the
 * algorithms of Hida, Li & Bailey's QD library, "accurate" addition).
 * IEEE double operations each rounded on its own: exact products by a fused
 * multiply-add where there is one, else split by Dekker's constant, and
 * contraction into fused multiply-adds turned off for these functions (GCC:
 * pushed and popped; clang: the rest of the including file, which must
 * want it off too).  It also needs
 * doubles evaluated as doubles and no reassociation: CD_DD_EXACT is 0 where
 * that is not so (x87, -ffast-math), and the caller then must not use it.
 * Valid while the values stay well inside the double range (|x| < 2^995
 * for the split, and far from the subnormals): the caller scales its
 * inputs. */
#ifndef CD_DOUBLE_DOUBLE_H
#define CD_DOUBLE_DOUBLE_H
#include <float.h>

/* doubles evaluated as doubles: 0, 1 (floats as doubles), or 16..64
 * (only narrower types widened: -march with AVX512-FP16 gives 16); not 2
 * (x87: long double) nor indeterminable (-1) */
#if (FLT_EVAL_METHOD == 0 || FLT_EVAL_METHOD == 1 || (FLT_EVAL_METHOD >= 16 && FLT_EVAL_METHOD <= 64)) && \
    !defined(__FAST_MATH__)
#define CD_DD_EXACT 1
#else
#define CD_DD_EXACT 0
#endif

#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#elif defined(__GNUC__)
#pragma GCC push_options
#pragma GCC optimize("fp-contract=off")
#endif

typedef struct {
    double hi, lo;
} cd_dd;

static inline cd_dd dd_from(double a) { return (cd_dd){a, 0}; }

/* a + b exactly, for |a| >= |b| or a = 0 (Dekker's fast two-sum) */
static inline cd_dd dd_quick_two_sum(double a, double b)
{
    const double s = a + b;
    return (cd_dd){s, b - (s - a)};
}

/* a + b exactly (Knuth's two-sum) */
static inline cd_dd dd_two_sum(double a, double b)
{
    const double s = a + b, bb = s - a;
    return (cd_dd){s, (a - (s - bb)) + (b - bb)};
}

/* a - b exactly */
static inline cd_dd dd_two_diff(double a, double b)
{
    const double s = a - b, bb = s - a;
    return (cd_dd){s, (a - (s - bb)) - (b + bb)};
}

/* a * b exactly: by a fused multiply-add where the machine has one (the
 * same exact rest, and immune to contraction: clang's -ffp-contract=fast
 * ignores the pragma above), else Dekker's product (each factor split
 * into 26 + 27 bits) */
#if defined(__FP_FAST_FMA)
static inline cd_dd dd_two_prod(double a, double b)
{
    const double p = a * b;
    return (cd_dd){p, __builtin_fma(a, b, -p)};
}
#else
static inline cd_dd dd_two_prod(double a, double b)
{
    const double split = 134217729.0; /* 2^27 + 1 */
    const double ca = split * a, a_hi = ca - (ca - a), a_lo = a - a_hi;
    const double cb = split * b, b_hi = cb - (cb - b), b_lo = b - b_hi;
    const double p = a * b;
    return (cd_dd){p, ((a_hi * b_hi - p) + a_hi * b_lo + a_lo * b_hi) + a_lo * b_lo};
}
#endif

static inline cd_dd dd_neg(cd_dd a) { return (cd_dd){-a.hi, -a.lo}; }

/* a + b with a relative error of a few 2^-106 even where they cancel */
static inline cd_dd dd_add(cd_dd a, cd_dd b)
{
    cd_dd s = dd_two_sum(a.hi, b.hi);
    const cd_dd t = dd_two_sum(a.lo, b.lo);
    s.lo += t.hi;
    s = dd_quick_two_sum(s.hi, s.lo);
    s.lo += t.lo;
    return dd_quick_two_sum(s.hi, s.lo);
}

static inline cd_dd dd_sub(cd_dd a, cd_dd b) { return dd_add(a, dd_neg(b)); }

static inline cd_dd dd_mul(cd_dd a, cd_dd b)
{
    cd_dd p = dd_two_prod(a.hi, b.hi);
    p.lo += a.hi * b.lo + a.lo * b.hi;
    return dd_quick_two_sum(p.hi, p.lo);
}

static inline cd_dd dd_mul_d(cd_dd a, double b)
{
    cd_dd p = dd_two_prod(a.hi, b);
    p.lo += a.lo * b;
    return dd_quick_two_sum(p.hi, p.lo);
}

/* a / b, b != 0: two quotient digits (relative error a few 2^-106) */
static inline cd_dd dd_div(cd_dd a, cd_dd b)
{
    const double q1 = a.hi / b.hi;
    const cd_dd r = dd_sub(a, dd_mul_d(b, q1));
    return dd_quick_two_sum(q1, r.hi / b.hi);
}

/* sqrt(a) for a >= 0 (NaN below): the double root and one Newton step */
static inline cd_dd dd_sqrt(cd_dd a)
{
    if (a.hi == 0) return dd_from(0);
    if (!(a.hi > 0)) return dd_from(__builtin_nan(""));
    const double x = 1.0 / __builtin_sqrt(a.hi), ax = a.hi * x;
    const cd_dd rest = dd_sub(a, dd_two_prod(ax, ax));
    return dd_two_sum(ax, rest.hi * (x * 0.5));
}

static inline cd_dd dd_dot3(const cd_dd a[3], const cd_dd b[3])
{
    return dd_add(dd_add(dd_mul(a[0], b[0]), dd_mul(a[1], b[1])), dd_mul(a[2], b[2]));
}

/* a x b */
static inline void dd_cross(const cd_dd a[3], const cd_dd b[3], cd_dd out[3])
{
    out[0] = dd_sub(dd_mul(a[1], b[2]), dd_mul(a[2], b[1]));
    out[1] = dd_sub(dd_mul(a[2], b[0]), dd_mul(a[0], b[2]));
    out[2] = dd_sub(dd_mul(a[0], b[1]), dd_mul(a[1], b[0]));
}

#if !defined(__clang__) && defined(__GNUC__)
#pragma GCC pop_options
#endif

#endif
