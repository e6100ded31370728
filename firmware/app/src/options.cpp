#include "mic/app/options.hpp"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <filesystem>

namespace mic::app {
namespace {

bool to_double(const char* s, double& v) {
  if (s == nullptr || *s == '\0') return false;
  char* end = nullptr;
  errno = 0;
  v = std::strtod(s, &end);
  return errno == 0 && end != nullptr && *end == '\0' && std::isfinite(v);
}

}  // namespace

std::string parse_options(int argc, const char* const* argv, Options& o) {
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const auto value = [&](const char*& v) -> std::string {
      if (i + 1 >= argc) return a + ": missing value";
      v = argv[++i];
      return {};
    };
    const auto number = [&](double& dst, double lo, bool lo_open, double hi, const char* range) -> std::string {
      const char* v = nullptr;
      if (std::string e = value(v); !e.empty()) return e;
      double x = 0.0;
      if (!to_double(v, x)) return a + ": expected a number, got '" + v + "'";
      if ((lo_open ? !(x > lo) : !(x >= lo)) || !(x <= hi)) return a + ": must be " + range + " (got " + v + ")";
      dst = x;
      return {};
    };
    std::string err;
    const char* v = nullptr;
    if (a == "--help" || a == "-h") {
      o.help = true;
    } else if (a == "--version") {
      o.version = true;
    } else if (a == "--scenario") {
      if ((err = value(v)).empty()) o.scenario = v;
    } else if (a == "--bus") {
      if ((err = value(v)).empty()) o.bus = v;
    } else if (a == "--mode") {
      if ((err = value(v)).empty()) {
        const std::string m = v;
        if (m == "realtime") o.lockstep = false;
        else if (m == "lockstep") o.lockstep = true;
        else err = "--mode: expected realtime or lockstep, got '" + m + "'";
      }
    } else if (a == "--duration") {
      err = number(o.duration_s, 0.0, true, 1e7, "> 0");
    } else if (a == "--rate-hz") {
      err = number(o.rate_hz, 0.0, true, 1e5, "in (0, 100000]");
    } else if (a == "--lcm-url") {
      if ((err = value(v)).empty()) o.lcm_url = v;
    } else if (a == "--sensor-deadline-frac") {
      err = number(o.sensor_deadline_frac, 0.0, true, 0.99, "in (0, 0.99]");
    } else if (a == "--lockstep-timeout-s") {
      err = number(o.lockstep_timeout_s, 0.0, true, 3600.0, "in (0, 3600]");
    } else if (a == "--no-rt") {
      o.rt = false;
    } else if (a == "--priority") {
      double p = 0.0;
      err = number(p, 1.0, false, 99.0, "an integer in 1..99");
      if (err.empty() && p != std::floor(p)) err = "--priority: must be an integer in 1..99";
      o.priority = static_cast<int>(p);
    } else if (a == "--status-period-s") {
      err = number(o.status_period_s, 0.0, false, 3600.0, ">= 0 (0 = off)");
    } else {
      err = "unknown argument '" + a + "' (see --help)";
    }
    if (!err.empty()) return err;
  }
  if (!o.help && !o.version && o.scenario.empty()) return "--scenario: required (scenarios/NAME.toml)";
  return {};
}

std::string resolve_scenario_path(const std::string& arg, const std::string& scenario_dir) {
  std::error_code ec;
  if (std::filesystem::is_regular_file(arg, ec)) return arg;
  // the rule of mic_sffr/scenario/scenario.py resolve_path: NAME or NAME.toml -> scenarios/NAME.toml
  const bool has_suffix = arg.size() > 5 && arg.compare(arg.size() - 5, 5, ".toml") == 0;
  const std::filesystem::path p = std::filesystem::path(scenario_dir) / (has_suffix ? arg : arg + ".toml");
  if (arg.find('/') == std::string::npos && std::filesystem::is_regular_file(p, ec)) return p.string();
  return arg;
}

}  // namespace mic::app
