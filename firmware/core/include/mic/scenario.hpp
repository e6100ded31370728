// Start-up scenario loader of the controller: reads the keys the controller
// needs from a scenario TOML file (with `extends` deep merge) into a
// ControllerConfig. Allocates; call at start-up only, never in the cycle.
// The plant's loader (mic_sffr/scenario/scenario.py) is the full validator of the
// file; this one checks every key it reads: presence, type, length and
// physical range, and names file and key in its message.
#pragma once

#include "mic/config.hpp"

#include <string>
#include <string_view>

namespace mic {

struct ScenarioResult {
  bool ok = false;
  std::string error;    // "<file>: key '<table.key>': <problem>" when !ok
  std::string name;     // scenario.name
  double duration_s = 0.0;  // scenario.duration_s (> 0); 0 when the key is absent (the app needs it
                            // unless its --duration flag is given)
  ControllerConfig config{};
  std::array<std::string, kMaxAppendages> appendage_name{};
  /// [obstacle]: not the controller's (it has no wall model); read for the core's test plant and
  /// the replay recorder (firmware/arm/host/record.cpp), which model the wall
  struct Obstacle {
    double x_m = 0.0;
    double stiffness_N_per_m = 0.0;
    bool at_cm = false;  ///< contact_point = "cm" (else "grasp2")
  } obstacle{};
};

/// Loads the scenario at `path` (a file path; `extends` is resolved relative
/// to the directory of the file that names it).
/// Merge rule of `extends`: tables merge key by key, recursively; any other
/// value (numbers, strings, arrays, arrays of tables such as [[appendage]])
/// in the derived file replaces the base's value.
ScenarioResult load_scenario(const std::string& path);

/// The same rules for a scenario held in memory (`text`), as if it were the
/// file `path` (which need not exist): `extends` resolves next to it, and
/// messages name it. The fuzz target's entry point.
ScenarioResult load_scenario_text(std::string_view text, const std::string& path);

}  // namespace mic
