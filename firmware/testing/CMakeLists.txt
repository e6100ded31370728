# Test support shared by several test binaries (not linked into any product).
add_library(mic_alloc_counter STATIC alloc_counter.cpp)
target_include_directories(mic_alloc_counter PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(mic_alloc_counter PUBLIC Threads::Threads PRIVATE mic_warnings)
