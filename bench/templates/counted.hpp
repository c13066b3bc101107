// The operation counter's real type: a double whose arithmetic counts itself. The generated C
// is compiled as C++ with this header forced in (-include) and its real typedef'd to
// hybridgen_counted; everything else in the library is unchanged. Not part of the library.
#pragma once
#include <cmath>

// Operation counts, shared by the library and the counting program.
struct hybridgen_counts {
  long flops;                             // + - * / (also in += -= *= /=); negation, fabs and comparisons are not counted
  long sqrt, sin, cos, atan2, hypot, fabs; // libm calls
};
extern hybridgen_counts hybridgen_count;

struct hybridgen_counted {
  double v;
  hybridgen_counted() = default;
  hybridgen_counted(double x) : v(x) {}
  // sin_cos's quadrant, n = (int)k: a conversion, not a flop.
  explicit operator int() const { return static_cast<int>(v); }
};
using hc = hybridgen_counted;

inline hc operator+(hc a, hc b) { ++hybridgen_count.flops; return a.v + b.v; }
inline hc operator-(hc a, hc b) { ++hybridgen_count.flops; return a.v - b.v; }
inline hc operator*(hc a, hc b) { ++hybridgen_count.flops; return a.v * b.v; }
inline hc operator/(hc a, hc b) { ++hybridgen_count.flops; return a.v / b.v; }
inline hc operator-(hc a) { return -a.v; }
inline hc &operator+=(hc &a, hc b) { ++hybridgen_count.flops; a.v += b.v; return a; }
inline hc &operator-=(hc &a, hc b) { ++hybridgen_count.flops; a.v -= b.v; return a; }
inline hc &operator*=(hc &a, hc b) { ++hybridgen_count.flops; a.v *= b.v; return a; }
inline hc &operator/=(hc &a, hc b) { ++hybridgen_count.flops; a.v /= b.v; return a; }
inline bool operator<(hc a, hc b) { return a.v < b.v; }
inline bool operator>(hc a, hc b) { return a.v > b.v; }
inline bool operator<=(hc a, hc b) { return a.v <= b.v; }
inline bool operator>=(hc a, hc b) { return a.v >= b.v; }
inline bool operator==(hc a, hc b) { return a.v == b.v; }
inline bool operator!=(hc a, hc b) { return a.v != b.v; }
inline hc sqrt(hc a) { ++hybridgen_count.sqrt; return std::sqrt(a.v); }
inline hc sin(hc a) { ++hybridgen_count.sin; return std::sin(a.v); }
inline hc cos(hc a) { ++hybridgen_count.cos; return std::cos(a.v); }
inline hc atan2(hc a, hc b) { ++hybridgen_count.atan2; return std::atan2(a.v, b.v); }
inline hc hypot(hc a, hc b) { ++hybridgen_count.hypot; return std::hypot(a.v, b.v); }
inline hc fabs(hc a) { ++hybridgen_count.fabs; return std::fabs(a.v); }
// Only in configuration code (the controller's and the sampled loop's filter pole), which no
// counted function calls: not counted.
inline hc exp(hc a) { return std::exp(a.v); }
inline bool isfinite(hc a) { return std::isfinite(a.v); }
