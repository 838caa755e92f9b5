// Counts heap allocations made by this test program (global operator new is replaced in
// alloc_counter.cpp), so a test can assert that a hot call allocates nothing.
#pragma once

#include <cstddef>

namespace rgbdflow::test {

// Number of operator new calls since program start.
std::size_t allocation_count();
// False in a sanitizer build: AddressSanitizer owns malloc, so the counter does not interpose it
// (its frees would meet blocks ASan never allocated); tests that count skip.
bool allocation_counting();

}  // namespace rgbdflow::test
