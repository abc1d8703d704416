// The header compiles as C++17 (-std=c++17 -Wall -Wextra -Wpedantic -Werror), types are
// what C++ callers expect, and the C++ wrapper compiles alongside.
#include <photofuse.h>
#include "photofuse.hpp"

#include <cstddef>
#include <cstdio>
#include <cstring>
#include <type_traits>

static_assert(std::is_same_v<std::underlying_type_t<pf_status>, uint32_t>, "pf_status is uint32_t-based");
static_assert(std::is_same_v<decltype(pf_register(nullptr, nullptr, nullptr, nullptr, nullptr)), pf_status>,
              "pf_register returns pf_status");
static_assert(std::is_trivially_copyable_v<pf_icp_result> && std::is_standard_layout_v<pf_icp_result>,
              "results are plain C structs");
static_assert(std::is_standard_layout_v<pf_points> && sizeof(pf_points) == 32, "pf_points layout (LP64)");
static_assert(sizeof(pf_similarity) == 13 * sizeof(double), "pf_similarity is scale, rotation[9], translation[3]");
static_assert(PF_SCALAR_TYPE_F32 == 1 && PF_SCALAR_TYPE_F64 == 2, "scalar type values");
static_assert(std::is_same_v<std::underlying_type_t<pf_distortion_model>, uint32_t>, "pf_distortion_model is uint32_t");
static_assert(PF_DISTORTION_MODEL_NONE == 0 && PF_DISTORTION_MODEL_BUNDLER == 1 &&
                  PF_DISTORTION_MODEL_SIMPLE_RADIAL == 2 && PF_DISTORTION_MODEL_RADIAL == 3 &&
                  PF_DISTORTION_MODEL_OPENCV == 4,
              "distortion model values");
static_assert(std::is_trivially_copyable_v<pf_camera> && std::is_standard_layout_v<pf_camera> &&
                  sizeof(pf_camera) == 176 && offsetof(pf_camera, distortion_model) == 40 &&
                  offsetof(pf_camera, distortion) == 48 && offsetof(pf_camera, rotation) == 80 &&
                  offsetof(pf_camera, translation) == 152,
              "pf_camera layout");
static_assert(std::is_same_v<decltype(pf_camera_set_len(nullptr)), size_t>, "pf_camera_set_len returns size_t");
static_assert(!std::is_copy_constructible_v<pf::CameraSet> && std::is_nothrow_move_constructible_v<pf::CameraSet>,
              "pf::CameraSet is a move-only owner");
static_assert(PF_VERSION_MAJOR >= 0 && PF_VERSION_MINOR >= 0 && PF_VERSION_PATCH >= 0, "version macros");

int main() {
  if (std::strcmp(pf_version_string(), PF_VERSION_STRING) != 0 || pf_abi_version() != PF_ABI_VERSION) {
    std::fprintf(stderr, "version mismatch: library %s/%u, header %s/%u\n", pf_version_string(), pf_abi_version(),
                 PF_VERSION_STRING, static_cast<unsigned>(PF_ABI_VERSION));
    return 1;
  }
  const pf_icp_params p = pf_icp_params_default();
  std::printf("C++17: photofuse %s, ABI %u, default max_iterations %u\n", pf_version_string(), pf_abi_version(),
              p.max_iterations);
  return 0;
}
