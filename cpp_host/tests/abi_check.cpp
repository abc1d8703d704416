// The loaded library is the one the header and the CMake package describe.
#include <photofuse.h>
#include "photofuse.hpp"

#include <cstdio>
#include <cstring>
#include <string>

#ifndef PF_PACKAGE_VERSION
#error "PF_PACKAGE_VERSION (photofuse_VERSION from photofuseConfig.cmake) must be defined"
#endif
#ifndef PF_PACKAGE_ABI_VERSION
#error "PF_PACKAGE_ABI_VERSION (photofuse_ABI_VERSION from photofuseConfig.cmake) must be defined"
#endif

static int failures = 0;
#define EXPECT(cond, ...)                                     \
  do {                                                        \
    if (!(cond)) {                                            \
      std::fprintf(stderr, "FAIL %s:%d: %s: ", __FILE__, __LINE__, #cond); \
      std::fprintf(stderr, __VA_ARGS__);                      \
      std::fprintf(stderr, "\n");                             \
      ++failures;                                             \
    }                                                         \
  } while (0)

int main() {
  EXPECT(pf_abi_version() == PF_ABI_VERSION, "library ABI %u, header %u", pf_abi_version(), (unsigned)PF_ABI_VERSION);
  EXPECT(pf_abi_version() == PF_PACKAGE_ABI_VERSION, "library ABI %u, package %u", pf_abi_version(),
         (unsigned)PF_PACKAGE_ABI_VERSION);
  EXPECT(std::strcmp(pf_version_string(), PF_VERSION_STRING) == 0, "library %s, header %s", pf_version_string(),
         PF_VERSION_STRING);
  EXPECT(std::strcmp(pf_version_string(), PF_PACKAGE_VERSION) == 0, "library %s, package %s", pf_version_string(),
         PF_PACKAGE_VERSION);
  const std::string composed = std::to_string(PF_VERSION_MAJOR) + "." + std::to_string(PF_VERSION_MINOR) + "." +
                               std::to_string(PF_VERSION_PATCH);
  EXPECT(composed == PF_VERSION_STRING, "MAJOR.MINOR.PATCH %s vs %s", composed.c_str(), PF_VERSION_STRING);
  EXPECT(pf::abi_matches(), "pf::abi_matches()");

  // Status strings: every code has one, unknown codes too; static storage.
  const unsigned codes[] = {PF_STATUS_OK, PF_STATUS_NULL_ARGUMENT, PF_STATUS_INVALID_ARGUMENT, PF_STATUS_INVALID_ENUM,
                            PF_STATUS_BUFFER_TOO_SMALL, PF_STATUS_NON_FINITE_INPUT, PF_STATUS_TOO_FEW_POINTS,
                            PF_STATUS_TOO_FEW_CORRESPONDENCES, PF_STATUS_IO, PF_STATUS_PARSE, PF_STATUS_UNSUPPORTED,
                            PF_STATUS_CANCELLED, PF_STATUS_PANIC, PF_STATUS_INTERNAL};
  for (unsigned c : codes) {
    const char* s = pf_status_str(c);
    EXPECT(s && *s && std::strcmp(s, "unknown status") != 0, "pf_status_str(%u) = %s", c, s ? s : "(null)");
  }
  EXPECT(std::strcmp(pf_status_str(12345), "unknown status") == 0, "pf_status_str(12345) = %s", pf_status_str(12345));
  EXPECT(std::strcmp(pf_status_str(PF_STATUS_OK), "ok") == 0, "pf_status_str(0) = %s", pf_status_str(0));

  // Defaults are valid parameters.
  const pf_icp_params p = pf_icp_params_default();
  EXPECT(p.max_iterations >= 1 && p.coarse_alignment && p.estimate_scale && p.max_samples >= 3,
         "defaults: max_iterations %u coarse %d scale %d samples %zu", p.max_iterations, p.coarse_alignment,
         p.estimate_scale, p.max_samples);
  EXPECT(std::strcmp(pf_last_error_message(), "") == 0, "no error yet, got `%s`", pf_last_error_message());

  if (failures) return 1;
  std::printf("ABI %u, version %s: library, header and CMake package agree\n", pf_abi_version(), pf_version_string());
  return 0;
}
