// mic::Fixed: a saturating Q31.32 fixed-point scalar in an int64 (1 sign bit,
// 31 integer bits, 32 fraction bits), for Controller<Fixed>.
//
//   range      [-2^31, 2^31 - 2^-32] = +-2.147e9
//   resolution 2^-32 = 2.33e-10 (every result is rounded to nearest, ties away from zero)
//
// Every operation that leaves the range clamps to the nearest end and counts
// one saturation (fixed_saturations(); one counter per program, read and
// reset by the caller: there are no threads in the control task). A division
// by zero, sqrt of a negative number and exp overflow also saturate and count.
// The arithmetic is integer-only and portable (the 64 x 64 -> 128-bit products
// and the 128 / 64 divisions are written out in 32-bit halves), so the host and
// a Cortex-M give bit-identical results. exp, sin, cos are range reduction +
// Taylor polynomials in the same arithmetic; sqrt is the exact integer square
// root, rounded. No floating point except the explicit conversions.
//
// Q31.32 rather than Q15.16: the 9x9 task-space solves of the paper's robot
// overflow Q15.16 (products of masses and squared lengths times inverse
// Jacobian entries); see firmware/arm/README.md for the ranges.
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <limits>

namespace mic {

namespace fixed_detail {

struct U128 {
  std::uint64_t hi = 0, lo = 0;
};

inline U128 mul_u64(std::uint64_t a, std::uint64_t b) {
  const std::uint64_t a0 = a & 0xFFFFFFFFu, a1 = a >> 32, b0 = b & 0xFFFFFFFFu, b1 = b >> 32;
  const std::uint64_t p00 = a0 * b0, p01 = a0 * b1, p10 = a1 * b0, p11 = a1 * b1;
  const std::uint64_t mid = (p00 >> 32) + (p01 & 0xFFFFFFFFu) + (p10 & 0xFFFFFFFFu);
  U128 r;
  r.lo = (p00 & 0xFFFFFFFFu) | (mid << 32);
  r.hi = p11 + (p01 >> 32) + (p10 >> 32) + (mid >> 32);
  return r;
}
inline bool ge(const U128& a, const U128& b) { return a.hi != b.hi ? a.hi > b.hi : a.lo >= b.lo; }
inline U128 add(const U128& a, const U128& b) {
  U128 r;
  r.lo = a.lo + b.lo;
  r.hi = a.hi + b.hi + (r.lo < a.lo ? 1u : 0u);
  return r;
}
inline U128 sub(const U128& a, const U128& b) {
  U128 r;
  r.lo = a.lo - b.lo;
  r.hi = a.hi - b.hi - (a.lo < b.lo ? 1u : 0u);
  return r;
}
inline U128 shr(const U128& a, int n) {  // 0 < n < 64
  U128 r;
  r.lo = (a.lo >> n) | (a.hi << (64 - n));
  r.hi = a.hi >> n;
  return r;
}
inline bool is_zero(const U128& a) { return a.hi == 0 && a.lo == 0; }
inline std::uint64_t mag(std::int64_t v) {
  return v < 0 ? std::uint64_t{0} - static_cast<std::uint64_t>(v) : static_cast<std::uint64_t>(v);
}

}  // namespace fixed_detail

/// Saturations since the last reset (every Fixed operation of the program).
inline std::uint32_t& fixed_saturations() {
  static std::uint32_t n = 0;
  return n;
}

class Fixed {
 public:
  static constexpr int kFracBits = 32;
  static constexpr std::int64_t kOne = std::int64_t{1} << kFracBits;
  static constexpr std::int64_t kMaxRaw = std::numeric_limits<std::int64_t>::max();
  static constexpr std::int64_t kMinRaw = std::numeric_limits<std::int64_t>::min();

  constexpr Fixed() = default;
  /// Exact for |v| < 2^31 (Eigen and the core write Scalar(0), Scalar(1), S(2)).
  constexpr Fixed(int v) : raw_(from_int(v)) {}  // NOLINT: implicit, exact
  /// Rounded to nearest; saturates (and counts) outside the range, NaN -> 0 (counted).
  constexpr explicit Fixed(double v) : raw_(from_double(v)) {}
  constexpr explicit Fixed(float v) : raw_(from_double(static_cast<double>(v))) {}

  static constexpr Fixed from_raw(std::int64_t r) {
    Fixed f;
    f.raw_ = r;
    return f;
  }
  constexpr std::int64_t raw() const { return raw_; }
  constexpr explicit operator double() const { return static_cast<double>(raw_) * (1.0 / 4294967296.0); }
  constexpr explicit operator float() const { return static_cast<float>(static_cast<double>(*this)); }

  static constexpr Fixed max() { return from_raw(kMaxRaw); }
  static constexpr Fixed lowest() { return from_raw(kMinRaw); }
  static constexpr Fixed epsilon() { return from_raw(1); }

  friend Fixed operator+(Fixed a, Fixed b) {
    std::int64_t r;
    if (__builtin_add_overflow(a.raw_, b.raw_, &r)) return saturate(a.raw_ > 0);
    return from_raw(r);
  }
  friend Fixed operator-(Fixed a, Fixed b) {
    std::int64_t r;
    if (__builtin_sub_overflow(a.raw_, b.raw_, &r)) return saturate(a.raw_ >= 0);
    return from_raw(r);
  }
  friend Fixed operator-(Fixed a) {
    if (a.raw_ == kMinRaw) return saturate(true);
    return from_raw(-a.raw_);
  }
  friend Fixed operator+(Fixed a) { return a; }
  /// (a b) >> 32 of the exact 128-bit product, rounded.
  friend Fixed operator*(Fixed a, Fixed b) {
    using namespace fixed_detail;
    const bool neg = (a.raw_ < 0) != (b.raw_ < 0);
    U128 p = mul_u64(mag(a.raw_), mag(b.raw_));
    p = add(p, U128{0, std::uint64_t{1} << 31});
    if (p.hi >> 31) return saturate(!neg);
    return signed_result((p.hi << 32) | (p.lo >> 32), neg);
  }
  /// (a << 32) / b by long division, rounded; b = 0 saturates.
  friend Fixed operator/(Fixed a, Fixed b) {
    using namespace fixed_detail;
    const bool neg = (a.raw_ < 0) != (b.raw_ < 0);
    const std::uint64_t d = mag(b.raw_);
    const std::uint64_t n = mag(a.raw_);
    if (d == 0) {
      if (n == 0) {
        ++fixed_saturations();
        return Fixed();
      }
      return saturate(!neg);
    }
    const std::uint64_t hi = n >> 32, lo = n << 32;
    if (hi >= d) return saturate(!neg);
    std::uint64_t r = hi, q = 0;
    for (int i = 63; i >= 0; --i) {
      const bool top = (r >> 63) != 0;
      r = (r << 1) | ((lo >> i) & 1u);
      q <<= 1;
      if (top || r >= d) {
        r -= d;
        q |= 1u;
      }
    }
    if (r >= d - r) {  // remainder >= d / 2: round away from zero
      if (q == ~std::uint64_t{0}) return saturate(!neg);
      ++q;
    }
    return signed_result(q, neg);
  }
  Fixed& operator+=(Fixed b) { return *this = *this + b; }
  Fixed& operator-=(Fixed b) { return *this = *this - b; }
  Fixed& operator*=(Fixed b) { return *this = *this * b; }
  Fixed& operator/=(Fixed b) { return *this = *this / b; }

  friend constexpr bool operator==(Fixed a, Fixed b) { return a.raw_ == b.raw_; }
  friend constexpr bool operator!=(Fixed a, Fixed b) { return a.raw_ != b.raw_; }
  friend constexpr bool operator<(Fixed a, Fixed b) { return a.raw_ < b.raw_; }
  friend constexpr bool operator>(Fixed a, Fixed b) { return a.raw_ > b.raw_; }
  friend constexpr bool operator<=(Fixed a, Fixed b) { return a.raw_ <= b.raw_; }
  friend constexpr bool operator>=(Fixed a, Fixed b) { return a.raw_ >= b.raw_; }

  /// Clamp to the end of the range on the sign's side, counted.
  static Fixed saturate(bool positive) {
    ++fixed_saturations();
    return from_raw(positive ? kMaxRaw : kMinRaw);
  }

 private:
  static constexpr std::int64_t from_int(int v) { return static_cast<std::int64_t>(v) * kOne; }
  static constexpr std::int64_t from_double(double v) {
    if (!(v == v)) return count_and(0);
    const double s = v * 4294967296.0;
    if (s >= 9223372036854775807.0) return count_and(kMaxRaw);
    if (s <= -9223372036854775808.0) return count_and(kMinRaw);
    return static_cast<std::int64_t>(s >= 0 ? s + 0.5 : s - 0.5);
  }
  static std::int64_t count_and(std::int64_t r) {
    ++fixed_saturations();
    return r;
  }
  static Fixed signed_result(std::uint64_t m, bool neg) {
    if (neg) {
      if (m > std::uint64_t{1} << 63) return saturate(false);
      return from_raw(static_cast<std::int64_t>(std::uint64_t{0} - m));
    }
    if (m > static_cast<std::uint64_t>(kMaxRaw)) return saturate(true);
    return from_raw(static_cast<std::int64_t>(m));
  }

  std::int64_t raw_ = 0;
};

// ---------------------------------------------------------------------------
// Functions found by argument-dependent lookup (the core writes
// `using std::cos; cos(x)`, Eigen calls abs, sqrt, isfinite the same way).
// ---------------------------------------------------------------------------

inline Fixed abs(Fixed a) { return a < Fixed() ? -a : a; }
inline Fixed abs2(Fixed a) { return a * a; }
/// Saturating arithmetic never produces infinities or NaN: saturation is counted instead.
inline bool isfinite(Fixed) { return true; }
inline bool isnan(Fixed) { return false; }
inline bool isinf(Fixed) { return false; }
inline Fixed floor(Fixed a) { return Fixed::from_raw(a.raw() & ~(Fixed::kOne - 1)); }
inline Fixed real(Fixed a) { return a; }
inline Fixed imag(Fixed) { return Fixed(); }
inline Fixed conj(Fixed a) { return a; }

/// Exact integer square root of raw << 32, rounded to nearest; a < 0 saturates to 0 (counted).
inline Fixed sqrt(Fixed a) {
  using namespace fixed_detail;
  if (a.raw() < 0) {
    ++fixed_saturations();
    return Fixed();
  }
  U128 n{static_cast<std::uint64_t>(a.raw()) >> 32, static_cast<std::uint64_t>(a.raw()) << 32};
  U128 res{0, 0};
  U128 bit{std::uint64_t{1} << 62, 0};  // 2^126, the largest even power below 2^128
  while (!is_zero(bit) && !ge(n, bit)) bit = shr(bit, 2);
  while (!is_zero(bit)) {
    const U128 t = add(res, bit);
    if (ge(n, t)) {
      n = sub(n, t);
      res = add(shr(res, 1), bit);
    } else {
      res = shr(res, 1);
    }
    bit = shr(bit, 2);
  }
  if (ge(n, add(res, U128{0, 1}))) res = add(res, U128{0, 1});  // remainder > res: round up
  return Fixed::from_raw(static_cast<std::int64_t>(res.lo));
}

namespace fixed_detail {
inline constexpr Fixed kLn2 = Fixed(0.69314718055994530942);
inline constexpr Fixed kHalfPi = Fixed(1.57079632679489661923);
inline constexpr Fixed kInvLn2 = Fixed(1.44269504088896340736);
inline constexpr Fixed kTwoOverPi = Fixed(0.63661977236758134308);

/// Nearest integer of a (ties away from zero).
inline std::int64_t round_int(Fixed a) {
  const std::int64_t h = Fixed::kOne / 2;
  return a.raw() >= 0 ? (a.raw() + h) >> Fixed::kFracBits : -((-a.raw() + h) >> Fixed::kFracBits);
}
}  // namespace fixed_detail

/// exp(a): a = k ln2 + r, |r| <= ln2 / 2, exp(r) by its Taylor series (terms
/// down to the resolution), times 2^k by a rounded shift. exp(a) >= 2^31 saturates.
inline Fixed exp(Fixed a) {
  using namespace fixed_detail;
  if (a > Fixed(21.487562597)) return Fixed::saturate(true);  // ln(2^31)
  if (a < Fixed(-23)) return Fixed();                         // below half the resolution
  const std::int64_t k = round_int(a * kInvLn2);
  const Fixed r = a - Fixed(static_cast<int>(k)) * kLn2;
  Fixed term(1), sum(1);
  for (int i = 1; i <= 14 && term != Fixed(); ++i) {
    term = term * r / Fixed(i);
    sum += term;
  }
  if (k >= 0) {
    const std::int64_t raw = sum.raw();
    if (k >= 31 || raw > (Fixed::kMaxRaw >> k)) return Fixed::saturate(true);
    return Fixed::from_raw(raw << k);
  }
  const int s = static_cast<int>(-k);
  if (s >= 63) return Fixed();
  return Fixed::from_raw((sum.raw() + (std::int64_t{1} << (s - 1))) >> s);
}

namespace fixed_detail {
/// sin and cos of |r| <= pi/4 by their Taylor series.
inline void sincos_reduced(Fixed r, Fixed* s, Fixed* c) {
  const Fixed r2 = r * r;
  Fixed ts = r, tc(1);
  Fixed ss = ts, cc = tc;
  for (int i = 1; i <= 8; ++i) {
    ts = -ts * r2 / Fixed((2 * i) * (2 * i + 1));
    tc = -tc * r2 / Fixed((2 * i - 1) * (2 * i));
    ss += ts;
    cc += tc;
  }
  *s = ss;
  *c = cc;
}
/// sin and cos of a: a = k pi/2 + r, then the quadrant.
inline void sincos(Fixed a, Fixed* s, Fixed* c) {
  const std::int64_t k = round_int(a * kTwoOverPi);
  const Fixed r = a - Fixed(static_cast<int>(k)) * kHalfPi;
  Fixed sr, cr;
  sincos_reduced(r, &sr, &cr);
  switch (static_cast<int>(k & 3)) {
    case 0: *s = sr; *c = cr; break;
    case 1: *s = cr; *c = -sr; break;
    case 2: *s = -sr; *c = -cr; break;
    default: *s = -cr; *c = sr; break;
  }
}
}  // namespace fixed_detail

/// |a| up to 2^31 * pi / 2 is reduced exactly in the quadrant count; the
/// reduced angle carries the error of k * (pi/2 rounded), k * 1.2e-10.
inline Fixed sin(Fixed a) {
  Fixed s, c;
  fixed_detail::sincos(a, &s, &c);
  return s;
}
inline Fixed cos(Fixed a) {
  Fixed s, c;
  fixed_detail::sincos(a, &s, &c);
  return c;
}

}  // namespace mic

namespace Eigen {
template <>
struct NumTraits<mic::Fixed> : GenericNumTraits<mic::Fixed> {
  using Real = mic::Fixed;
  using NonInteger = mic::Fixed;
  using Literal = mic::Fixed;
  using Nested = mic::Fixed;
  enum {
    IsInteger = 0,
    IsSigned = 1,
    IsComplex = 0,
    RequireInitialization = 1,
    ReadCost = 1,
    AddCost = 2,
    MulCost = 20,
  };
  static inline mic::Fixed epsilon() { return mic::Fixed::epsilon(); }
  /// Tolerance of Eigen's approximate comparisons: about 2^12 resolutions.
  static inline mic::Fixed dummy_precision() { return mic::Fixed::from_raw(std::int64_t{1} << 12); }
  static inline mic::Fixed highest() { return mic::Fixed::max(); }
  static inline mic::Fixed lowest() { return mic::Fixed::lowest(); }
  static inline mic::Fixed infinity() { return mic::Fixed::max(); }
  static inline mic::Fixed quiet_NaN() { return mic::Fixed(); }
  static inline int digits10() { return 9; }
  static inline int digits() { return 63; }
};
}  // namespace Eigen
