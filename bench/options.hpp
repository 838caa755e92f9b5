// bench/options.hpp: the command line of the bench programs that are not Google Benchmark ones:
// "--name value" pairs, and --help.
#pragma once

#include <cstdio>
#include <stdexcept>
#include <string>

namespace rgbdflow::bench {

// Calls on_option(name, value) for each "--name value" pair of argv; on_option returns false for
// a name it does not know. Returns -1 when the program should run, else the exit status after
// printing `usage` (a line naming the options; "usage: PROGRAM " comes first): 0 for --help or
// -h (on stdout); 2 for an unknown name, a name without a value, or a value that on_option could
// not convert (std::invalid_argument, std::out_of_range), with what was wrong (on stderr).
template <typename F>
int parse_options(int argc, char** argv, const char* usage, F&& on_option) {
  auto fail = [&](const std::string& why) {
    std::fprintf(stderr, "%s: %s\nusage: %s %s\n", argv[0], why.c_str(), argv[0], usage);
    return 2;
  };
  for (int i = 1; i < argc; i += 2) {
    const std::string name = argv[i];
    if (name == "--help" || name == "-h") {
      std::printf("usage: %s %s\n", argv[0], usage);
      return 0;
    }
    if (i + 1 >= argc) return fail(name + " needs a value");
    const std::string value = argv[i + 1];
    try {
      if (!on_option(name, value)) return fail("unknown option " + name);
    } catch (const std::invalid_argument&) {
      return fail("bad value '" + value + "' for " + name);
    } catch (const std::out_of_range&) {
      return fail("value '" + value + "' for " + name + " is out of range");
    }
  }
  return -1;
}

}  // namespace rgbdflow::bench
