#include "kernels/dispatch.hpp"

#include <stdexcept>
#include <xsimd/xsimd.hpp>

namespace fracdem::kernels {

bool isa_supported(Isa isa) {
  const auto a = xsimd::available_architectures();
  switch (isa) {
    case Isa::scalar:
      return true;
    case Isa::avx2:
      return a.avx2 && a.fma3_avx2;
    case Isa::avx512:
      return a.avx512f;
  }
  return false;
}

Isa best_isa() {
  if (isa_supported(Isa::avx512)) return Isa::avx512;
  if (isa_supported(Isa::avx2)) return Isa::avx2;
  return Isa::scalar;
}

const char* isa_name(Isa isa) {
  switch (isa) {
    case Isa::scalar:
      return "scalar";
    case Isa::avx2:
      return "avx2";
    case Isa::avx512:
      return "avx512";
  }
  return "?";
}

Isa parse_isa(std::string_view s) {
  if (s == "scalar") return Isa::scalar;
  if (s == "avx2") return Isa::avx2;
  if (s == "avx512") return Isa::avx512;
  if (s == "auto" || s.empty()) return best_isa();
  throw std::invalid_argument("kernel '" + std::string(s) +
                              "' is not one of scalar, avx2, avx512, auto");
}

std::string feature_name(const SceneFeatures& f) {
  std::string n;
  auto add = [&](bool on, const char* what) {
    if (!on) return;
    if (!n.empty()) n += "+";
    n += what;
  };
  add(f.friction, "friction");
  add(f.contact_plasticity, "contact-plasticity");
  add(f.bond_plasticity, "bond-plasticity");
  add(f.periodic, "periodic");
  if (n.empty()) n = "elastic";
  if (!f.rotation) n += "+no-rotation";
  return n;
}

KernelSet select_kernels(const SceneFeatures& f, Isa isa, Precision precision) {
  if (!isa_supported(isa))
    throw std::invalid_argument(std::string("kernel '") + isa_name(isa) +
                                "' needs an instruction set this CPU lacks");
  const KernelTable t = isa == Isa::avx512 ? kernel_table_avx512()
                        : isa == Isa::avx2 ? kernel_table_avx2()
                                           : kernel_table_scalar();
  const int p = precision == Precision::f32 ? 1 : 0;
  KernelSet k;
  k.isa = isa;
  k.precision = precision;
  k.features = f;
  k.width = p ? t.width_f32 : t.width_f64;
  k.contact = t.contact[p][contact_index(f.friction, f.contact_plasticity, f.periodic)];
  k.bond = t.bond[p][bond_index(f.bond_plasticity, f.periodic, f.friction, f.contact_plasticity)];
  const int r = f.rotation ? 1 : 0;
  k.kick = t.kick[r];
  k.damp = t.damp[r];
  k.kick_drift = t.kick_drift[r];
  k.damp_kick = t.damp_kick[r];
  k.fused = t.fused[r];
  k.name = std::string(isa_name(isa)) + (p ? "/f32/" : "/f64/") + feature_name(f);
  return k;
}

}  // namespace fracdem::kernels
