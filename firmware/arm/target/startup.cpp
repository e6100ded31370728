// Start-up for the Cortex-M harness: vector table, .data copy, .bss clear,
// stack painting, static constructors, main, exit through semihosting.
// No C library start files (-nostartfiles): nothing runs that is not here.
#include <cstdint>

#include "semihosting.hpp"

extern "C" {
extern std::uint32_t __data_start[], __data_end[], __data_load[], __bss_start[], __bss_end[];
extern std::uint32_t __stack_limit[], __stack_top[];
extern void (*__init_array_start[])();
extern void (*__init_array_end[])();
int mic_main();
void mic_reset_handler();
void mic_fault_handler();
}

namespace {
constexpr std::uint32_t kPaint = 0xC5AC5AC5u;
}

// Stack painting: every word of the stack below the start-up frame holds
// kPaint; the deepest word that does not is the worst stack depth of the run.
std::uint32_t mic_stack_used_bytes() {
  const std::uint32_t* p = __stack_limit;
  while (p < __stack_top && *p == kPaint) ++p;
  return static_cast<std::uint32_t>(reinterpret_cast<std::uintptr_t>(__stack_top) -
                                    reinterpret_cast<std::uintptr_t>(p));
}
std::uint32_t mic_stack_size_bytes() {
  return static_cast<std::uint32_t>(reinterpret_cast<std::uintptr_t>(__stack_top) -
                                    reinterpret_cast<std::uintptr_t>(__stack_limit));
}

extern "C" __attribute__((noreturn, used)) void mic_reset_handler() {
  // FPU on (CPACR: CP10, CP11 full access) before any floating-point code.
  volatile std::uint32_t* cpacr = reinterpret_cast<volatile std::uint32_t*>(0xE000ED88u);
  *cpacr = *cpacr | (0xFu << 20);
  __asm volatile("dsb\n isb" ::: "memory");
  for (std::uint32_t *s = __data_load, *d = __data_start; d < __data_end;) *d++ = *s++;
  for (std::uint32_t* d = __bss_start; d < __bss_end;) *d++ = 0;
  // Paint from the stack limit up to 256 bytes below the current frame.
  std::uint32_t* sp;
  __asm volatile("mov %0, sp" : "=r"(sp));
  for (volatile std::uint32_t* p = __stack_limit; p < sp - 64;) *p++ = kPaint;
  for (auto* f = __init_array_start; f < __init_array_end; ++f) (*f)();
  const int rc = mic_main();
  mic::semi::exit(rc);
}

extern "C" __attribute__((noreturn)) void mic_fault_handler() {
  mic::semi::write0("FAULT: hard fault / exception on the target\n");
  mic::semi::exit(3);
}

// Cortex-M vector table: initial SP, reset, then the fault handlers.
__attribute__((section(".vectors"), used)) void* const mic_vectors[16] = {
    reinterpret_cast<void*>(__stack_top),
    reinterpret_cast<void*>(mic_reset_handler),
    reinterpret_cast<void*>(mic_fault_handler),  // NMI
    reinterpret_cast<void*>(mic_fault_handler),  // HardFault
    reinterpret_cast<void*>(mic_fault_handler),  // MemManage
    reinterpret_cast<void*>(mic_fault_handler),  // BusFault
    reinterpret_cast<void*>(mic_fault_handler),  // UsageFault
    nullptr, nullptr, nullptr, nullptr,
    reinterpret_cast<void*>(mic_fault_handler),  // SVC
    reinterpret_cast<void*>(mic_fault_handler),  // DebugMon
    nullptr,
    reinterpret_cast<void*>(mic_fault_handler),  // PendSV
    reinterpret_cast<void*>(mic_fault_handler),  // SysTick (not enabled as an interrupt)
};

// Static objects are never destroyed (the firmware does not return from main
// in flight; the harness exits through semihosting): no destructor list.
extern "C" {
void* __dso_handle = nullptr;
int __cxa_atexit(void (*)(void*), void*, void*) { return 0; }
}
