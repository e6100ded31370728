// ARM semihosting (the debugger's, here QEMU's, services over `bkpt 0xAB`):
// console output, host files and exit. The only I/O of the target harness.
#pragma once

#include <cstddef>
#include <cstdint>

namespace mic::semi {

inline int call(int op, const void* arg) {
  register int r0 __asm("r0") = op;
  register const void* r1 __asm("r1") = arg;
  __asm volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
  return r0;
}

inline void write0(const char* s) { call(0x04, s); }  // SYS_WRITE0

inline std::size_t length(const char* s) {
  std::size_t n = 0;
  while (s[n]) ++n;
  return n;
}

/// SYS_OPEN; mode 0 = "r", 1 = "rb", 4 = "w", 5 = "wb". Returns a handle or -1.
inline int open(const char* path, int mode) {
  const std::uintptr_t a[3] = {reinterpret_cast<std::uintptr_t>(path), static_cast<std::uintptr_t>(mode),
                               length(path)};
  return call(0x01, a);
}
inline int close(int h) {
  const std::uintptr_t a[1] = {static_cast<std::uintptr_t>(h)};
  return call(0x02, a);
}
/// SYS_WRITE: returns the number of bytes NOT written (0 = all).
inline int write(int h, const void* p, std::size_t n) {
  const std::uintptr_t a[3] = {static_cast<std::uintptr_t>(h), reinterpret_cast<std::uintptr_t>(p), n};
  return call(0x05, a);
}
/// SYS_READ: returns the number of bytes NOT read (0 = all).
inline int read(int h, void* p, std::size_t n) {
  const std::uintptr_t a[3] = {static_cast<std::uintptr_t>(h), reinterpret_cast<std::uintptr_t>(p), n};
  return call(0x06, a);
}

/// SYS_EXIT_EXTENDED: ADP_Stopped_ApplicationExit with the status
/// (QEMU returns it as its own exit status).
[[noreturn]] inline void exit(int status) {
  const std::uintptr_t a[2] = {0x20026u, static_cast<std::uintptr_t>(status)};
  for (;;) call(0x20, a);  // SYS_EXIT_EXTENDED
}

}  // namespace mic::semi
