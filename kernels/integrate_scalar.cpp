// The scalar twin of the damping kernel as a plain function (integrate_impl.hpp's loop on
// double), for tests that check the formula by hand.
#include "kernels/integrate_scalar.hpp"

#include "kernels/integrate_impl.hpp"

namespace fracdem::kernels {

void damp_scalar(const DynamicsView& s, cspan damping, const double g[3], const DampingView& d) {
  if (s.tx.empty())
    damp_block<double, false>(s, damping, g, d, 0, s.flags.size());
  else
    damp_block<double, true>(s, damping, g, d, 0, s.flags.size());
}

}  // namespace fracdem::kernels
