// Minimal assertions for the ctest executables: EXPECT records and continues, REQUIRE stops.
#ifndef PHOTOFUSE_HOST_TEST_UTIL_HPP
#define PHOTOFUSE_HOST_TEST_UTIL_HPP

#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <string>

namespace pft {
inline int& failures() {
  static int n = 0;
  return n;
}
inline void report(const char* file, int line, const char* cond, const std::string& detail) {
  std::fprintf(stderr, "FAIL %s:%d: %s%s%s\n", file, line, cond, detail.empty() ? "" : ": ", detail.c_str());
  ++failures();
}
inline int finish(const char* name) {
  if (failures()) {
    std::fprintf(stderr, "%s: %d check(s) failed\n", name, failures());
    return 1;
  }
  std::printf("%s: all checks passed\n", name);
  return 0;
}
}  // namespace pft

#define EXPECT(cond, detail)                                     \
  do {                                                           \
    if (!(cond)) {                                               \
      std::ostringstream pft_os_;                                \
      pft_os_ << detail;                                         \
      pft::report(__FILE__, __LINE__, #cond, pft_os_.str());     \
    }                                                            \
  } while (0)

#define REQUIRE(cond, detail)                                    \
  do {                                                           \
    if (!(cond)) {                                               \
      std::ostringstream pft_os_;                                \
      pft_os_ << detail;                                         \
      pft::report(__FILE__, __LINE__, #cond, pft_os_.str());     \
      std::exit(1);                                              \
    }                                                            \
  } while (0)

#endif  // PHOTOFUSE_HOST_TEST_UTIL_HPP
