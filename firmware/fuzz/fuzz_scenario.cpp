// Fuzz target: the controller's scenario loader (firmware/core/src/scenario.cpp)
// on arbitrary TOML text, as if it were the file scenarios/fuzz.toml (so an
// `extends = "base"` in the input merges the real base file).
//
// Properties checked (abort = finding):
//  - no crash, no UB, no unbounded recursion, whatever the text (ASan, UBSan);
//  - a rejected file has a message naming a file ("<path>...: ...");
//  - an accepted file gives finite numbers, and Controller::configure() on it
//    either succeeds or returns a message (never crashes).
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <memory>
#include <string>
#include <string_view>

#include "mic/controller.hpp"
#include "mic/scenario.hpp"

#ifndef MIC_SCENARIO_DIR
#define MIC_SCENARIO_DIR "scenarios"
#endif

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::string path = std::string(MIC_SCENARIO_DIR) + "/fuzz.toml";
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  const mic::ScenarioResult r = mic::load_scenario_text(text, path);
  if (!r.ok) {
    if (r.error.empty() || r.error.find(": ") == std::string::npos) std::abort();
    if (r.error.rfind(MIC_SCENARIO_DIR, 0) != 0) std::abort();  // names the file first
    return 0;
  }
  const auto& c = r.config;
  const double xs[] = {c.base_mass_kg, c.base_inertia_kgm2, c.object_mass_kg, c.rate_Hz, c.desired_mass_kg,
                       c.stiffness_N_per_m, c.damping_Ns_per_m, c.thrust_limit_N[0], c.thrust_limit_N[1]};
  for (double x : xs)
    if (!std::isfinite(x)) std::abort();
  static auto ctl = std::make_unique<mic::Controller<double>>();
  (void)ctl->configure(c);
  return 0;
}
