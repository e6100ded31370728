// Low-pass filter for the contact-force estimate (a departure from the paper,
// see README "Departures from the paper and why").
//
// Order 1: y' = w (x - y); order 2: two such sections in cascade (critically
// damped, both poles at -w), w = 2 pi f_c. Each section is discretised exactly
// for a zero-order-held input over the measured period dt:
//   y_k = y_{k-1} + (1 - exp(-w dt)) (x_k - y_{k-1}),
// so a varying period is handled and the DC gain is exactly 1 (the steady
// contact force, hence Kp e = -F_c of Eq. 16, is not changed). f_c <= 0: off,
// the output is the input (the paper's law). No heap, no exceptions.
#pragma once

#include <cmath>

#include "mic/types.hpp"

namespace mic {

template <class S, int Dim>
class LowPass {
 public:
  using Vec = Eigen::Matrix<S, Dim, 1>;

  /// cutoff_Hz <= 0 disables the filter; order 1 or 2.
  void configure(double cutoff_Hz, int order) {
    w_ = cutoff_Hz > 0.0 ? 2.0 * 3.14159265358979323846 * cutoff_Hz : 0.0;
    order_ = order == 2 ? 2 : 1;
    reset();
  }
  bool enabled() const { return w_ > 0.0; }
  int order() const { return order_; }

  /// Next input starts the filter at that value (no start-up transient).
  void reset() { primed_ = false; }

  /// Starts the filter from the state y0 (both sections): the next input is
  /// filtered from there. The controller starts its contact filter clean,
  /// start(0): the first Eq. (28) estimate is not a value to hold.
  void start(const Vec& y0) {
    y1_ = y0;
    y2_ = y0;
    primed_ = true;
  }

  /// One sample of input x after a period dt (s); returns the filtered value.
  const Vec& update(const Vec& x, S dt) {
    if (!enabled()) {
      y2_ = x;
      return y2_;
    }
    if (!primed_) {
      y1_ = x;
      y2_ = x;
      primed_ = true;
      return y2_;
    }
    using std::exp;
    const S a = S(1) - exp(-static_cast<S>(w_) * dt);
    y1_ += a * (x - y1_);
    if (order_ == 2) {
      y2_ += a * (y1_ - y2_);
    } else {
      y2_ = y1_;
    }
    return y2_;
  }
  const Vec& value() const { return y2_; }

 private:
  double w_ = 0.0;
  int order_ = 1;
  bool primed_ = false;
  Vec y1_ = Vec::Zero();
  Vec y2_ = Vec::Zero();
};

}  // namespace mic
