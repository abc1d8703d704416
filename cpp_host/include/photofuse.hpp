// photofuse.hpp: a thin C++17 layer over the C API in photofuse.h.
//
// Failures become pf::Error (the status and the thread's pf_last_error_message(), copied at
// once because the library's buffer lives only until the next pf_ call on this thread).
// Handles get move-only owners: pf::CameraSet owns a pf_camera_set through a std::unique_ptr
// whose deleter is pf_camera_set_free, pf::PhotoSet a pf_photo_set (pf_photo_set_free). Header-only; every function is inline (safe in many TUs).
#ifndef PHOTOFUSE_HPP
#define PHOTOFUSE_HPP

#include <photofuse.h>

#include <cstddef>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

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

/// The name of a pf_distortion_model value.
inline const char* distortion_model_str(uint32_t model) noexcept {
  switch (model) {
    case PF_DISTORTION_MODEL_NONE: return "none";
    case PF_DISTORTION_MODEL_BUNDLER: return "bundler";
    case PF_DISTORTION_MODEL_SIMPLE_RADIAL: return "simple_radial";
    case PF_DISTORTION_MODEL_RADIAL: return "radial";
    case PF_DISTORTION_MODEL_OPENCV: return "opencv";
    default: return "unknown";
  }
}

/// Frees a pf_camera_set; the deleter of pf::CameraSetPtr.
struct CameraSetDeleter {
  void operator()(pf_camera_set* set) const noexcept { pf_camera_set_free(set); }
};
using CameraSetPtr = std::unique_ptr<pf_camera_set, CameraSetDeleter>;

/// An owned pf_camera_set (move-only). Every failing call throws pf::Error.
class CameraSet {
public:
  /// pf_camera_set_new_from_file: a COLMAP model folder, a Bundler .out or a MeshLab .mlp.
  static CameraSet load(const std::string& path) {
    pf_camera_set* raw = nullptr;
    check(pf_camera_set_new_from_file(path.c_str(), &raw));
    return CameraSet(CameraSetPtr(raw));
  }

  explicit CameraSet(CameraSetPtr handle) noexcept : handle_(std::move(handle)) {}

  /// The C handle, still owned by this object (NULL after a move).
  pf_camera_set* get() const noexcept { return handle_.get(); }

  size_t size() const noexcept { return pf_camera_set_len(handle_.get()); }

  pf_camera camera(size_t index) const {
    pf_camera c{};
    check(pf_camera_set_get_camera(handle_.get(), index, &c));
    return c;
  }

  /// The image as the file names it (unresolved). Throws std::out_of_range for a bad index.
  std::string image_path(size_t index) const {
    const char* p = pf_camera_set_image_path(handle_.get(), index);
    if (!p) throw std::out_of_range("pf::CameraSet::image_path: index " + std::to_string(index) + " of " +
                                    std::to_string(size()));
    return p;
  }

  /// The reader's warnings, copied.
  std::vector<std::string> warnings() const {
    std::vector<std::string> out;
    const size_t n = pf_camera_set_warning_count(handle_.get());
    for (size_t i = 0; i < n; ++i) out.emplace_back(pf_camera_set_warning(handle_.get(), i));
    return out;
  }

  /// Pixels of `points` through camera `index`: x0, y0, x1, y1, ... (NaN for points behind).
  std::vector<double> project(size_t index, const pf_points& points) const {
    std::vector<double> pixels(2 * points.count);
    size_t written = 0;
    check(pf_camera_set_project(handle_.get(), index, &points, pixels.data(), pixels.size(), &written));
    pixels.resize(written);
    return pixels;
  }

  /// Moves every camera (and the SfM points) into the frame `target_from_source` maps into.
  void transform(const pf_similarity& target_from_source) {
    check(pf_camera_set_transform(handle_.get(), &target_from_source));
  }

  /// Writes the set in the format `path` names.
  void write(const std::string& path) const { check(pf_camera_set_write(handle_.get(), path.c_str())); }

private:
  CameraSetPtr handle_;
};

/// Frees a pf_photo_set; the deleter of pf::PhotoSetPtr.
struct PhotoSetDeleter {
  void operator()(pf_photo_set* set) const noexcept { pf_photo_set_free(set); }
};
using PhotoSetPtr = std::unique_ptr<pf_photo_set, PhotoSetDeleter>;

/// An owned pf_photo_set (move-only): photos (a camera of a set, copied, and an image) for
/// pf::project_colors. Every failing call throws pf::Error; a failed add leaves the set unchanged.
class PhotoSet {
public:
  PhotoSet() {
    pf_photo_set* raw = nullptr;
    check(pf_photo_set_new(&raw));
    handle_.reset(raw);
  }

  /// The C handle, still owned by this object (NULL after a move).
  pf_photo_set* get() const noexcept { return handle_.get(); }

  size_t size() const noexcept { return pf_photo_set_len(handle_.get()); }

  /// pf_photo_set_add_file: camera `camera_index` of `cameras` and the image file at `path`.
  void add_file(const CameraSet& cameras, size_t camera_index, const std::string& path) {
    check(pf_photo_set_add_file(handle_.get(), cameras.get(), camera_index, path.c_str()));
  }

  /// pf_photo_set_add_image: camera `camera_index` of `cameras` and the pixels of `image` (copied).
  void add_image(const CameraSet& cameras, size_t camera_index, const pf_image_view& image) {
    check(pf_photo_set_add_image(handle_.get(), cameras.get(), camera_index, &image));
  }

private:
  PhotoSetPtr handle_;
};

/// The default projection parameters.
inline pf_projection_params default_projection_params() { return pf_projection_params_default(); }

/// What pf_project_colors returns, per point: colour (r, g, b in 0..1, 3 floats per point),
/// the blending weight sum, the number of photos that contributed (0: unseen) and the mean
/// displacement the local correction applied (pixels; 0 without correction).
struct ColorField {
  std::vector<float> rgb;
  std::vector<float> weight_sum;
  std::vector<uint16_t> n_photos;
  std::vector<float> displacement_px;
};

/// pf_project_colors that throws: `normals` NULL to estimate them, `faces` 3 * face_count
/// vertex indices (NULL for a cloud), `params` NULL for the defaults.
inline ColorField project_colors(const pf_points& points, const PhotoSet& photos, const uint32_t* faces = nullptr,
                                 size_t face_count = 0, const pf_points* normals = nullptr,
                                 const pf_projection_params* params = nullptr) {
  ColorField f;
  f.rgb.resize(3 * points.count);
  f.weight_sum.resize(points.count);
  f.n_photos.resize(points.count);
  f.displacement_px.resize(points.count);
  size_t written = 0;
  check(pf_project_colors(&points, normals, faces, face_count, photos.get(), params, f.rgb.data(), f.rgb.size(),
                          f.weight_sum.data(), f.n_photos.data(), f.displacement_px.data(), &written));
  f.rgb.resize(written);
  return f;
}

}  // namespace pf

#endif  // PHOTOFUSE_HPP
