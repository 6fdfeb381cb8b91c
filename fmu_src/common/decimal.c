/* decimal.c: see decimal.h. Big-integer arithmetic decides every rounding exactly; the doubles are
 * taken apart through their IEEE 754 binary64 bits. */
#include "common/decimal.h"

#include <stdint.h>
#include <stdio.h>
#include <string.h>

/* ---------------------------------------------------------------- big unsigned integers
 * The largest number formed is below 2^3800 (see compare_midpoint), far within 136 limbs. */

#define BIG_LIMBS 136

typedef struct {
    int n;                        /* limbs in use; 0 is the number 0 */
    uint32_t limb[BIG_LIMBS];     /* least significant first */
} Big;

static void big_set(Big *b, uint64_t v)
{
    b->n = 0;
    for (; v != 0; v >>= 32)
        b->limb[b->n++] = (uint32_t)v;
}

static void big_copy(Big *to, const Big *from)
{
    to->n = from->n;
    memcpy(to->limb, from->limb, sizeof(uint32_t) * (size_t)from->n);
}

/* b = b * factor + addend */
static void big_mul_add(Big *b, uint32_t factor, uint32_t addend)
{
    uint64_t carry = addend;
    int i;
    for (i = 0; i < b->n; i++) {
        uint64_t p = (uint64_t)b->limb[i] * factor + carry;
        b->limb[i] = (uint32_t)p;
        carry = p >> 32;
    }
    if (carry != 0)
        b->limb[b->n++] = (uint32_t)carry;
    while (b->n > 0 && b->limb[b->n - 1] == 0)     /* only a factor 0 leaves zero limbs on top */
        b->n--;
}

/* b = b * base^k, base 5 or 10, by the largest powers that fit a limb */
static void big_mul_pow(Big *b, uint32_t base, long k)
{
    uint32_t chunk = base == 5 ? 1220703125u : 1000000000u;   /* 5^13, 10^9 */
    long per_chunk = base == 5 ? 13 : 9;
    for (; k >= per_chunk; k -= per_chunk)
        big_mul_add(b, chunk, 0);
    for (chunk = 1; k > 0; k--)
        chunk *= base;
    big_mul_add(b, chunk, 0);
}

static void big_shift_left(Big *b, long bits)
{
    int limbs = (int)(bits / 32), s = (int)(bits % 32), i;
    if (b->n == 0 || bits <= 0)
        return;
    if (s != 0) {
        uint32_t carry = 0;
        for (i = 0; i < b->n; i++) {
            uint32_t v = b->limb[i];
            b->limb[i] = (v << s) | carry;
            carry = v >> (32 - s);
        }
        if (carry != 0)
            b->limb[b->n++] = carry;
    }
    if (limbs > 0) {
        memmove(b->limb + limbs, b->limb, sizeof(uint32_t) * (size_t)b->n);
        memset(b->limb, 0, sizeof(uint32_t) * (size_t)limbs);
        b->n += limbs;
    }
}

/* b = b * v for v < 2^64 */
static void big_mul_u64(Big *b, uint64_t v)
{
    Big high;
    uint64_t carry = 0;
    int i, n;
    big_copy(&high, b);
    big_mul_add(b, (uint32_t)v, 0);
    big_mul_add(&high, (uint32_t)(v >> 32), 0);
    big_shift_left(&high, 32);
    n = high.n > b->n ? high.n : b->n;
    for (i = 0; i < n; i++) {                  /* b += high */
        uint64_t s = (uint64_t)(i < high.n ? high.limb[i] : 0) + (i < b->n ? b->limb[i] : 0) + carry;
        b->limb[i] = (uint32_t)s;
        carry = s >> 32;
    }
    b->n = n;
    if (carry != 0)
        b->limb[b->n++] = (uint32_t)carry;
}

/* b = b / d; returns the remainder */
static uint32_t big_divide(Big *b, uint32_t d)
{
    uint64_t r = 0;
    int i;
    for (i = b->n - 1; i >= 0; i--) {
        uint64_t cur = (r << 32) | b->limb[i];
        b->limb[i] = (uint32_t)(cur / d);
        r = cur % d;
    }
    while (b->n > 0 && b->limb[b->n - 1] == 0)
        b->n--;
    return (uint32_t)r;
}

static int big_compare(const Big *a, const Big *b)
{
    int i;
    if (a->n != b->n)
        return a->n < b->n ? -1 : 1;
    for (i = a->n - 1; i >= 0; i--)
        if (a->limb[i] != b->limb[i])
            return a->limb[i] < b->limb[i] ? -1 : 1;
    return 0;
}

/* ---------------------------------------------------------------- doubles as bits */

#define INF_BITS UINT64_C(0x7FF0000000000000)

static uint64_t bits_of(double x)
{
    uint64_t b;
    memcpy(&b, &x, sizeof b);
    return b;
}

static double double_of(uint64_t b)
{
    double x;
    memcpy(&x, &b, sizeof x);
    return x;
}

/* A non-negative double (bits below or at INF_BITS, which stands for 2^1024) as m * 2^e. */
static void split(uint64_t bits, uint64_t *m, int *e)
{
    int field = (int)(bits >> 52);
    *m = bits & ((UINT64_C(1) << 52) - 1);
    if (field == 0) {
        *e = -1074;
    } else {
        *m |= UINT64_C(1) << 52;
        *e = field - 1075;
    }
}

/* ---------------------------------------------------------------- parsing */

/* Significant digits kept; the ones beyond only count as "some nonzero digit follows". A
 * midpoint between two doubles has at most 768 significant digits, so no rounding changes. */
#define MAX_DIGITS 800

static const double exact_powers[23] = {1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11,
                                        1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};

/* Sign of V - midpoint(bits, bits + 1), for V = a / b10. */
static int compare_midpoint(const Big *a, const Big *b10, uint64_t bits)
{
    uint64_t m1, m2, s;
    int e1, e2, e0, k;
    Big left, right;
    split(bits, &m1, &e1);
    split(bits + 1, &m2, &e2);
    e0 = e1 < e2 ? e1 : e2;                          /* e1 <= e2 <= e1 + 1 */
    s = (m1 << (e1 - e0)) + (m2 << (e2 - e0));       /* midpoint = s * 2^(e0 - 1), s < 2^55 */
    k = e0 - 1;
    big_copy(&left, a);                              /* a * 2^-k against b10 * s * 2^k */
    big_shift_left(&left, -k);
    big_copy(&right, b10);
    big_mul_u64(&right, s);
    big_shift_left(&right, k);
    return big_compare(&left, &right);
}

/* The double nearest to D * 10^e10 (D given by its n digits, at most MAX_DIGITS + 1), for
 * -1126 <= e10 and n + e10 <= 309; INF_BITS if it rounds beyond the largest double. */
static uint64_t nearest(const char *digits, int n, long e10)
{
    Big a, b10;
    uint64_t m19 = 0, bits;
    double guess;
    long scale;
    int i, n19 = n < 19 ? n : 19, c;
    for (i = 0; i < n19; i++)
        m19 = m19 * 10 + (uint64_t)(digits[i] - '0');
    if (n <= 15 && e10 >= -22 && e10 <= 22)          /* exact operands: one rounding, the right one */
        return bits_of(e10 >= 0 ? (double)m19 * exact_powers[e10] : (double)m19 / exact_powers[-e10]);
    /* a guess a few units in the last place off: each step rounds once, and no step under- or
     * overflows before the last (they move monotonically towards the result) */
    guess = (double)m19;
    for (scale = e10 + (n - n19); scale > 22; scale -= 22)
        guess *= 1e22;
    for (; scale < -22; scale += 22)
        guess /= 1e22;
    guess = scale >= 0 ? guess * exact_powers[scale] : guess / exact_powers[-scale];
    bits = bits_of(guess);
    if (bits >= INF_BITS)
        bits = INF_BITS - 1;
    /* exactly: V = a / b10 */
    big_set(&a, 0);
    for (i = 0; i < n; i++)
        big_mul_add(&a, 10, (uint32_t)(digits[i] - '0'));
    big_set(&b10, 1);
    if (e10 > 0)
        big_mul_pow(&a, 10, e10);
    else
        big_mul_pow(&b10, 10, -e10);
    while (bits < INF_BITS && compare_midpoint(&a, &b10, bits) > 0)
        bits++;
    while (bits > 0 && bits < INF_BITS && compare_midpoint(&a, &b10, bits - 1) < 0)
        bits--;
    if (bits >= INF_BITS)
        return INF_BITS;
    /* midpoint(bits - 1) <= V <= midpoint(bits): a tie goes to the even neighbour */
    c = compare_midpoint(&a, &b10, bits);
    if (c == 0 && (bits & 1))
        return bits + 1;
    if (bits > 0 && (bits & 1) && compare_midpoint(&a, &b10, bits - 1) == 0)
        return bits - 1;
    return bits;
}

static int is_word(const char *text, const char *word)   /* case-insensitive, all of text */
{
    for (; *word != '\0'; text++, word++)
        if ((*text | 0x20) != *word)
            return 0;
    return *text == '\0';
}

static int is_digit(char c) { return c >= '0' && c <= '9'; }

DecimalStatus decimal_parse(const char *text, double *value)
{
    char digits[MAX_DIGITS + 1];
    const char *p = text;
    int n = 0, negative = 0, any_digit = 0, sticky = 0;
    long long e10 = 0, exponent = 0;
    uint64_t bits;
    *value = 0.0;
    if (*p == '+' || *p == '-')
        negative = *p++ == '-';
    if (is_word(p, "inf") || is_word(p, "infinity") || is_word(p, "nan")) {
        *value = (p[0] | 0x20) == 'n' ? double_of(UINT64_C(0x7FF8000000000000)) : double_of(INF_BITS);
        if (negative)
            *value = -*value;
        return DECIMAL_NOT_FINITE;
    }
    for (; is_digit(*p); p++, any_digit = 1) {       /* V = digits * 10^e10 as the digits go */
        if (n == 0 && *p == '0')
            continue;
        if (n < MAX_DIGITS)
            digits[n++] = *p;
        else
            e10++, sticky |= *p != '0';
    }
    if (*p == '.')
        for (p++; is_digit(*p); p++, any_digit = 1) {
            if (n == 0 && *p == '0')
                e10--;
            else if (n < MAX_DIGITS)
                digits[n++] = *p, e10--;
            else
                sticky |= *p != '0';
        }
    if (!any_digit)
        return DECIMAL_NOT_A_NUMBER;
    if (*p == 'e' || *p == 'E') {
        int exponent_negative = 0;
        p++;
        if (*p == '+' || *p == '-')
            exponent_negative = *p++ == '-';
        if (!is_digit(*p))
            return DECIMAL_NOT_A_NUMBER;
        for (; is_digit(*p); p++)
            if (exponent < 1000000000000LL)          /* beyond, no text is long enough to matter */
                exponent = exponent * 10 + (*p - '0');
        e10 += exponent_negative ? -exponent : exponent;
    }
    if (*p != '\0')
        return DECIMAL_NOT_A_NUMBER;
    if (sticky)
        digits[n++] = '1', e10--;
    if (n == 0 || n + e10 < -324) {                  /* below 10^-324: nearer to 0 than to 2^-1074 */
        bits = 0;
    } else if (n + e10 > 309) {                      /* at least 10^309 */
        bits = INF_BITS;
    } else {
        bits = nearest(digits, n, (long)e10);
    }
    *value = double_of(bits | (negative ? UINT64_C(1) << 63 : 0));
    return bits == INF_BITS ? DECIMAL_NOT_FINITE : DECIMAL_OK;
}

/* ---------------------------------------------------------------- printing */

/* The exact decimal digits of a positive finite double, without trailing zeros: x = 0.digits * 10^point.
 * Returns the number of digits (at most 767). */
static int exact_digits(uint64_t bits, char *digits, int *point)
{
    Big v;
    uint64_t m;
    int e, n = 0, e10 = 0, i;
    char reversed[800];
    split(bits, &m, &e);
    big_set(&v, m);
    if (e >= 0) {
        big_shift_left(&v, e);
    } else {                                          /* m / 2^-e = m * 5^-e / 10^-e */
        big_mul_pow(&v, 5, -e);
        e10 = e;
    }
    while (v.n > 0) {                                 /* nine digits per division */
        uint32_t chunk = big_divide(&v, 1000000000u);
        for (i = 0; i < 9 && (v.n > 0 || chunk != 0); i++, chunk /= 10)
            reversed[n++] = (char)('0' + chunk % 10);
    }
    for (i = 0; i < n; i++)
        digits[i] = reversed[n - 1 - i];
    *point = n + e10;
    while (n > 1 && digits[n - 1] == '0')
        n--;
    return n;
}

/* Rounds digits[0..n) to at most p digits, half to even (the digits are exact), dropping trailing
 * zeros; may carry into a new leading digit (point + 1). Returns the new count. */
static int round_digits(char *digits, int n, int p, int *point)
{
    int i, up;
    if (n <= p)
        return n;
    up = digits[p] > '5' || (digits[p] == '5' && (n > p + 1 || (digits[p - 1] - '0') % 2 == 1));
    n = p;
    if (up) {
        for (i = n - 1; i >= 0 && digits[i] == '9'; i--)
            digits[i] = '0';
        if (i < 0) {
            digits[0] = '1';
            n = 1;
            (*point)++;
        } else {
            digits[i]++;
        }
    }
    while (n > 1 && digits[n - 1] == '0')
        n--;
    return n;
}

/* %g's layout of 0.digits * 10^point with precision p (trailing zeros already dropped). */
static int layout(int negative, const char *digits, int n, int point, int p, char *out, size_t size)
{
    char text[48];                                  /* at most 17 digits, sign, point, exponent */
    int at = 0, x = point - 1, i;
    if (negative)
        text[at++] = '-';
    if (x < -4 || x >= p) {
        text[at++] = digits[0];
        if (n > 1) {
            text[at++] = '.';
            for (i = 1; i < n; i++)
                text[at++] = digits[i];
        }
        at += sprintf(text + at, "e%c%02d", x < 0 ? '-' : '+', x < 0 ? -x : x);
    } else if (x < 0) {
        text[at++] = '0';
        text[at++] = '.';
        for (i = 0; i < -x - 1; i++)
            text[at++] = '0';
        for (i = 0; i < n; i++)
            text[at++] = digits[i];
    } else {
        for (i = 0; i <= x; i++)
            text[at++] = i < n ? digits[i] : '0';
        if (n > x + 1) {
            text[at++] = '.';
            for (i = x + 1; i < n; i++)
                text[at++] = digits[i];
        }
    }
    if ((size_t)at + 1 > size)
        return -1;
    memcpy(out, text, (size_t)at);
    out[at] = '\0';
    return at;
}

int decimal_format(double x, int digits_wanted, char *out, size_t size)
{
    char exact[800], digits[800];
    uint64_t bits = bits_of(x), magnitude = bits & ~(UINT64_C(1) << 63);
    int negative = (int)(bits >> 63), n, point, p;
    if (magnitude >= INF_BITS) {
        const char *word = magnitude > INF_BITS ? "nan" : negative ? "-inf" : "inf";
        if (strlen(word) + 1 > size)
            return -1;
        return (int)strlen(strcpy(out, word));
    }
    if (magnitude == 0)
        return layout(negative, "0", 1, 1, 17, out, size);
    n = exact_digits(magnitude, exact, &point);
    if (digits_wanted >= 1) {
        p = digits_wanted > 17 ? 17 : digits_wanted;  /* 17 always read back exactly */
        memcpy(digits, exact, (size_t)n);
        n = round_digits(digits, n, p, &point);
        return layout(negative, digits, n, point, p, out, size);
    }
    for (p = 1; p <= 17; p++) {                       /* the fewest digits that read back as x */
        char text[40];
        int rounded_point = point, m;
        double back;
        memcpy(digits, exact, (size_t)n);
        m = round_digits(digits, n, p, &rounded_point);
        layout(0, digits, m, rounded_point, 17, text, sizeof text);
        if (decimal_parse(text, &back) == DECIMAL_OK && bits_of(back) == magnitude)
            return layout(negative, digits, m, rounded_point, 17, out, size);
    }
    return -1;                                        /* not reached: 17 digits always read back */
}
