// The allocator of the target: there is none.
//
// The link wraps every allocation entry point (-Wl,--wrap=NAME, target/CMakeLists.txt).
//  - The C library's allocator (_malloc_r, _sbrk, ...) and operator new/new[]
//    have no wrapper: any reference to them fails the link
//    ("undefined reference to `__wrap__malloc_r'").
//  - malloc, calloc, realloc and free are referenced by Eigen's fallback for
//    temporaries of run-time size (Eigen::internal::aligned_malloc, taken only
//    when a product or solve is larger than its fixed-capacity buffers; the
//    core's types never are, which the host's EIGEN_RUNTIME_NO_MALLOC test
//    checks). Their wrappers trap: the run ends with "HEAP USE" and status 5.
#include <cstddef>

#include "semihosting.hpp"

namespace {
[[noreturn]] void heap_trap(const char* fn) {
  mic::semi::write0("HEAP USE on the target: ");
  mic::semi::write0(fn);
  mic::semi::write0("\n");
  mic::semi::exit(5);
}
}  // namespace

extern "C" {
void* __wrap_malloc(std::size_t) { heap_trap("malloc"); }
void* __wrap_calloc(std::size_t, std::size_t) { heap_trap("calloc"); }
void* __wrap_realloc(void*, std::size_t) { heap_trap("realloc"); }
void __wrap_free(void* p) {
  if (p) heap_trap("free");
}
}
