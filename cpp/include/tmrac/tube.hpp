// The performance tube [u_c^-, u_c^+] and the exact minimiser of J = u^2 over it.
#pragma once

#include <algorithm>
#include <cmath>

namespace tmrac {

struct Band {
  double lower{-1.0};  //!< u_c^-, lower edge of the reference-input band
  double upper{1.0};   //!< u_c^+, upper edge

  bool valid() const noexcept {
    return std::isfinite(lower) && std::isfinite(upper) && lower <= upper;
  }
};

//! argmin over u_c in [lower, upper] of (v + g u_c)^2 with curvature g^2 > 0:
//! the unconstrained minimiser -v/g clamped to the band, (16) and Remark 3.
inline double tube_argmin(double v, double g, const Band& band) noexcept {
  // -v * (1/g), not -v/g (equal up to one rounding): g is known before v, so
  // the division runs in parallel with the computation of v.
  return std::clamp(-v * (1.0 / g), band.lower, band.upper);
}

}  // namespace tmrac
