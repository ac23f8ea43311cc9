// Shared helpers for the tests: reproducible random scenes, scratch folders.
#pragma once

#include <unistd.h>

#include <filesystem>
#include <random>
#include <string>
#include <system_error>

#include "core/model/domain.hpp"
#include "core/model/particles.hpp"

namespace fracdem::test {

// A scratch folder per test and process (ctest runs each test case in its own process, and
// other engineers may run the suite at the same time), removed with everything in it.
struct ScratchDir {
  std::filesystem::path path;
  explicit ScratchDir(const std::string& name)
      : path(std::filesystem::temp_directory_path() /
             ("fracdem_" + name + "_" + std::to_string(::getpid()))) {
    std::filesystem::remove_all(path);
    std::filesystem::create_directories(path);
  }
  ~ScratchDir() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;
};

// n spheres with radii uniform in [r_min, r_max], centres uniform in the domain (overlaps
// allowed: the neighbour search must not care), density 2650.
inline core::ParticleStore random_particles(std::size_t n, const core::Domain& d, double r_min,
                                            double r_max, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> ux(d.lo[0], d.hi[0]), uy(d.lo[1], d.hi[1]),
      uz(d.lo[2], d.hi[2]), ur(r_min, r_max);
  core::ParticleStore p;
  for (std::size_t k = 0; k < n; ++k) p.add(ux(rng), uy(rng), uz(rng), ur(rng), 2650.0, 0);
  return p;
}

// Box edge for n spheres of mean volume from radii in [r_min, r_max] at solid fraction phi.
inline double box_edge(std::size_t n, double r_min, double r_max, double phi) {
  // E[r^3] for r uniform in [a, b] is (b^4 - a^4) / (4 (b - a)).
  const double er3 = r_max == r_min
                         ? r_min * r_min * r_min
                         : (std::pow(r_max, 4) - std::pow(r_min, 4)) / (4 * (r_max - r_min));
  return std::cbrt(n * 4.0 / 3.0 * M_PI * er3 / phi);
}

}  // namespace fracdem::test
