// Command line of mic_controller (docs/cycle-contract.md). Start-up only:
// allocates, never called from the control task.
#pragma once

#include <string>

#include "mic_lcm_channels.h"  // generated from lcm_types/channels.txt: kDefaultUrl

namespace mic::app {

struct Options {
  std::string scenario;                 ///< --scenario (path; a bare NAME means scenarios/NAME.toml)
  std::string bus = "auto";             ///< --bus auto|udp|vcan0|IF (mic::bus::open_driver spec)
  bool lockstep = false;                ///< --mode realtime|lockstep
  double duration_s = -1.0;             ///< --duration; < 0: scenario.duration_s
  double rate_hz = -1.0;                ///< --rate-hz; < 0: controller.rate_Hz
  std::string lcm_url = mic_lcm::kDefaultUrl;  ///< --lcm-url (lcm_types/channels.txt)
  double sensor_deadline_frac = 0.6;    ///< --sensor-deadline-frac, in (0, 1)
  double lockstep_timeout_s = 2.0;      ///< --lockstep-timeout-s
  bool rt = true;                       ///< --no-rt clears: no SCHED_FIFO, no mlockall
  int priority = 80;                    ///< --priority, SCHED_FIFO 1..99
  double status_period_s = 0.2;         ///< --status-period-s; 0 = no status lines
  bool help = false;
  bool version = false;                 ///< --version
};

inline constexpr const char* kUsage =
    "usage: mic_controller --scenario scenarios/NAME.toml [--bus auto|udp|vcan0|IF]\n"
    "       [--mode realtime|lockstep] [--duration S] [--rate-hz HZ] [--lcm-url URL]\n"
    "       [--sensor-deadline-frac F] [--lockstep-timeout-s S] [--no-rt] [--priority P]\n"
    "       [--status-period-s S] [--version]\n";

/// Parses argv into `out`. Returns an empty string on success, else one line
/// naming the flag and the problem.
std::string parse_options(int argc, const char* const* argv, Options& out);

/// The scenario path to open: `arg` itself when it names a file, else
/// `<scenario_dir>/<arg>.toml` when that exists, else `arg` (the loader then
/// reports it as not found).
std::string resolve_scenario_path(const std::string& arg, const std::string& scenario_dir);

}  // namespace mic::app
