// sanitizers.hpp: whether this test program is built with AddressSanitizer (scripts/sanitize.sh).
// Under it, malloc is ASan's (freed memory waits in a quarantine of up to 256 MB, so RSS grows
// by design) and everything runs several times slower: tests of memory growth or allocation
// counts skip, and timing bounds must not assume a fast build.
#pragma once

#if defined(__SANITIZE_ADDRESS__)
#define RGBDFLOW_UNDER_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define RGBDFLOW_UNDER_ASAN 1
#endif
#endif
#ifndef RGBDFLOW_UNDER_ASAN
#define RGBDFLOW_UNDER_ASAN 0
#endif

// Not in namespace rgbdflow: the e2e tests have a function of that name.
namespace test_support {
inline constexpr bool kUnderAddressSanitizer = RGBDFLOW_UNDER_ASAN != 0;
// The factor by which waits and time bounds of tests that run the programs stretch: the
// sanitizer build takes about 5 s to load the plugins and start the first tick of the main job.
inline constexpr double kTimeScale = kUnderAddressSanitizer ? 5.0 : 1.0;
}  // namespace test_support
