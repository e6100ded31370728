// Cortex-M7 replay harness (QEMU mps2-an500, semihosting): the scenario's
// robot from the generated configuration header, measurements from the host
// file named on the semihosting command line, one command record per cycle
// to the second file. Steps are timed with SysTick on the processor clock;
// under `qemu-system-arm -icount shift=0` one instruction is one virtual ns
// and SysTick runs at the board's 25 MHz, so one tick = 40 instructions.
//   qemu-system-arm -M mps2-an500 -nographic -icount shift=0 -kernel ELF
//     -semihosting-config enable=on,target=native,arg=replay,arg=MEAS.bin,arg=OUT.bin
#include <cstdint>

#include "mic/controller.hpp"
#include "mic_scenario_config.hpp"  // generated from the scenario at build time
#include "replay.hpp"
#include "semihosting.hpp"

std::uint32_t mic_stack_used_bytes();
std::uint32_t mic_stack_size_bytes();

namespace {

using Scalar = MIC_SCALAR;

struct SysTick {
  static volatile std::uint32_t& reg(std::uintptr_t a) { return *reinterpret_cast<volatile std::uint32_t*>(a); }
  static void start() {
    reg(0xE000E014u) = 0x00FFFFFFu;  // RVR: full 24-bit range
    reg(0xE000E018u) = 0;            // CVR: clear
    reg(0xE000E010u) = 0x5u;         // CSR: enable, processor clock, no interrupt
  }
  static std::uint32_t now() { return reg(0xE000E018u); }
};

struct TargetIo {
  int in = -1, out = -1;
  bool read(void* p, std::size_t n) { return mic::semi::read(in, p, n) == 0; }
  bool write(const void* p, std::size_t n) { return mic::semi::write(out, p, n) == 0; }
  std::uint32_t ticks() { return SysTick::now(); }
  std::uint32_t elapsed(std::uint32_t t0, std::uint32_t t1) { return (t0 - t1) & 0x00FFFFFFu; }  // counts down
  void log(const char* s) { mic::semi::write0(s); }
};

void put_u32(const char* label, std::uint32_t v) {
  char buf[16];
  int n = 0;
  do {
    buf[n++] = static_cast<char>('0' + v % 10);
    v /= 10;
  } while (v);
  char s[20];
  int i = 0;
  while (n) s[i++] = buf[--n];
  s[i++] = '\n';
  s[i] = 0;
  mic::semi::write0(label);
  mic::semi::write0(s);
}

mic::Controller<Scalar> g_ctl;  // static storage: no heap, no large stack frame
char g_cmdline[256];

}  // namespace

extern "C" int mic_main() {
  // SYS_GET_CMDLINE: "replay MEAS OUT"
  std::uintptr_t blk[2] = {reinterpret_cast<std::uintptr_t>(g_cmdline), sizeof g_cmdline - 1};
  if (mic::semi::call(0x15, blk) != 0) {
    mic::semi::write0("replay: no semihosting command line (arg=replay,arg=MEAS,arg=OUT)\n");
    return 2;
  }
  char* argv[3] = {nullptr, nullptr, nullptr};
  int argc = 0;
  for (char* p = g_cmdline; *p && argc < 3;) {
    while (*p == ' ') *p++ = 0;
    if (!*p) break;
    argv[argc++] = p;
    while (*p && *p != ' ') ++p;
  }
  for (char* p = g_cmdline; p < g_cmdline + sizeof g_cmdline; ++p)
    if (*p == ' ') *p = 0;
  if (argc != 3) {
    mic::semi::write0("replay: usage: replay MEAS.bin OUT.bin\n");
    return 2;
  }
  TargetIo io;
  io.in = mic::semi::open(argv[1], 1);
  io.out = mic::semi::open(argv[2], 5);
  if (io.in < 0 || io.out < 0) {
    mic::semi::write0("replay: cannot open the measurement or command file\n");
    return 2;
  }
  SysTick::start();
  const int rc = mic::replay::run_replay(mic::generated::scenario_config(), g_ctl, io);
  mic::semi::close(io.in);
  mic::semi::close(io.out);
  put_u32("scenario_bytes_controller ", static_cast<std::uint32_t>(sizeof g_ctl));
  put_u32("stack_used_bytes ", mic_stack_used_bytes());
  put_u32("stack_size_bytes ", mic_stack_size_bytes());
  return rc;
}

// No I/O library: Eigen's and libstdc++'s fatal paths end here.
extern "C" void abort() {
  mic::semi::write0("abort\n");
  mic::semi::exit(4);
}
