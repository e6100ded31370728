// Host build of the replay harness (harness/replay.hpp): the same loop as the
// Cortex-M ELF, with the configuration from the scenario file (the host's
// loader) instead of the generated header.
//   mic_replay_host_<scalar> SCENARIO.toml MEAS.bin OUT.bin
#include <cstdio>

#include "mic/scenario.hpp"
#include "replay.hpp"

namespace {

struct HostIo {
  FILE* in = nullptr;
  FILE* out = nullptr;
  bool read(void* p, std::size_t n) { return std::fread(p, 1, n, in) == n; }
  bool write(const void* p, std::size_t n) { return std::fwrite(p, 1, n, out) == n; }
  std::uint32_t ticks() { return 0; }
  std::uint32_t elapsed(std::uint32_t, std::uint32_t) { return 0; }
  void log(const char* s) { std::fputs(s, stderr); }
};

mic::Controller<MIC_SCALAR> g_ctl;

}  // namespace

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: %s SCENARIO.toml MEAS.bin OUT.bin\n", argv[0]);
    return 2;
  }
  const mic::ScenarioResult sc = mic::load_scenario(argv[1]);
  if (!sc.ok) {
    std::fprintf(stderr, "%s\n", sc.error.c_str());
    return 1;
  }
  HostIo io;
  io.in = std::fopen(argv[2], "rb");
  if (!io.in) {
    std::perror(argv[2]);
    return 1;
  }
  io.out = std::fopen(argv[3], "wb");
  if (!io.out) {
    std::perror(argv[3]);
    return 1;
  }
  const int rc = mic::replay::run_replay(sc.config, g_ctl, io);
  std::fclose(io.in);
  if (std::fclose(io.out) != 0) return 1;
  return rc;
}
