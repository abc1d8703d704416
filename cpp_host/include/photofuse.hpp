// photofuse.hpp: a thin C++17 layer over the C API in photofuse.h.
//
// Failures become pf::Error (the status and the thread's pf_last_error_message(), copied at
// once because the library's buffer lives only until the next pf_ call on this thread).
// The C API has no handles yet, so there is nothing to free; when handles arrive they get
// move-only owners here. Header-only; every function is inline (safe in many TUs).
#ifndef PHOTOFUSE_HPP
#define PHOTOFUSE_HPP

#include <photofuse.h>

#include <cstdint>
#include <stdexcept>
#include <string>

namespace pf {

/// A failing pf_ call: its status code and the library's message.
class Error : public std::runtime_error {
public:
  Error(pf_status status, const std::string& message)
      : std::runtime_error(compose(status, message)), status_(status), message_(message) {}

  /// The status the call returned.
  pf_status status() const noexcept { return status_; }
  /// The library's message alone (pf_last_error_message() at the time of the failure).
  const std::string& message() const noexcept { return message_; }

private:
  static std::string compose(pf_status status, const std::string& message) {
    std::string s = "photofuse: ";
    s += pf_status_str(static_cast<uint32_t>(status));
    s += " (status " + std::to_string(static_cast<uint32_t>(status)) + ")";
    if (!message.empty()) s += ": " + message;
    return s;
  }

  pf_status status_;
  std::string message_;
};

/// Throws pf::Error unless `status` is PF_STATUS_OK. Call it right after the pf_ call.
inline void check(pf_status status) {
  if (status == PF_STATUS_OK) return;
  const char* msg = pf_last_error_message();
  throw Error(status, msg ? std::string(msg) : std::string());
}

/// The loaded library's version string ("0.1.0").
inline std::string version() { return pf_version_string(); }

/// True when the loaded library implements the ABI this header describes.
inline bool abi_matches() noexcept { return pf_abi_version() == PF_ABI_VERSION; }

/// Throws std::runtime_error when the loaded library's ABI differs from the header's.
inline void require_abi() {
  if (abi_matches()) return;
  throw std::runtime_error("photofuse: the loaded library has ABI version " +
                           std::to_string(pf_abi_version()) + " (" + pf_version_string() +
                           ") but this program was compiled against ABI version " +
                           std::to_string(PF_ABI_VERSION) + " (" PF_VERSION_STRING ")");
}

/// The default registration parameters.
inline pf_icp_params default_params() { return pf_icp_params_default(); }

/// pf_register that throws: `params` NULL for the defaults, `initial` NULL for the coarse
/// search (when params->coarse_alignment) or the identity.
inline pf_icp_result register_points(const pf_points& source, const pf_points& target,
                                     const pf_icp_params* params = nullptr,
                                     const pf_similarity* initial = nullptr) {
  pf_icp_result result{};
  check(pf_register(&source, &target, params, initial, &result));
  return result;
}

/// A view of `count` packed xyz triples of float or double.
inline pf_points points_view(const float* xyz, size_t count, size_t stride_bytes = 3 * sizeof(float)) {
  return pf_points{xyz, count, stride_bytes, PF_SCALAR_TYPE_F32};
}
inline pf_points points_view(const double* xyz, size_t count, size_t stride_bytes = 3 * sizeof(double)) {
  return pf_points{xyz, count, stride_bytes, PF_SCALAR_TYPE_F64};
}

/// The name of a pf_stop_reason value.
inline const char* stop_reason_str(uint32_t reason) noexcept {
  switch (reason) {
    case PF_STOP_REASON_CONVERGED_PARAMETERS: return "converged (parameters)";
    case PF_STOP_REASON_CONVERGED_RMSE: return "converged (rmse)";
    case PF_STOP_REASON_MAX_ITERATIONS: return "max iterations";
    default: return "unknown";
  }
}

}  // namespace pf

#endif  // PHOTOFUSE_HPP
