// cv_bridge.hpp: a borrowed view of an 8-bit BGR cv::Mat, and the C API's pf_image_view of
// one (pf_photo_set_add_image copies the pixels; nothing is copied here). Row y starts at data + y * step_bytes, so
// ROIs and padded rows pass without a copy; pixel (x, y) is 3 bytes B, G, R.
#ifndef PHOTOFUSE_HOST_CV_BRIDGE_HPP
#define PHOTOFUSE_HOST_CV_BRIDGE_HPP

#include <photofuse.h>

#include <opencv2/core.hpp>

#include <cstddef>
#include <cstdint>
#include <stdexcept>

namespace pfh {

struct ImageViewBgr8 {
  const uint8_t* data;
  uint32_t width;
  uint32_t height;
  size_t step_bytes;  // bytes from one row to the next, >= 3 * width
};

/// A view of `m`, which must be CV_8UC3 (OpenCV's BGR order) and non-empty; borrows `m`.
inline ImageViewBgr8 view_of(const cv::Mat& m) {
  if (m.empty() || m.type() != CV_8UC3 || m.dims != 2)
    throw std::invalid_argument("cv_bridge: need a non-empty 2-D CV_8UC3 (BGR) image");
  return ImageViewBgr8{m.data, static_cast<uint32_t>(m.cols), static_cast<uint32_t>(m.rows), m.step[0]};
}

/// The C API's view of `m` (CV_8UC3, BGR; CV_8UC4, BGRA: alpha is the mask; CV_16UC3 is
/// rejected because OpenCV's order is BGR and PF_PIXEL_FORMAT_RGB16 is RGB). Borrows `m`.
inline pf_image_view pf_view_of(const cv::Mat& m) {
  if (m.empty() || m.dims != 2 || (m.type() != CV_8UC3 && m.type() != CV_8UC4))
    throw std::invalid_argument("cv_bridge: need a non-empty 2-D CV_8UC3 (BGR) or CV_8UC4 (BGRA) image");
  const uint32_t format = m.type() == CV_8UC3 ? PF_PIXEL_FORMAT_BGR8 : PF_PIXEL_FORMAT_BGRA8;
  return pf_image_view{m.data, static_cast<uint32_t>(m.cols), static_cast<uint32_t>(m.rows), m.step[0], format};
}

/// A cv::Mat header over a view (no copy; the Mat does not own the pixels).
inline cv::Mat mat_of(const ImageViewBgr8& v) {
  return cv::Mat(static_cast<int>(v.height), static_cast<int>(v.width), CV_8UC3, const_cast<uint8_t*>(v.data),
                 v.step_bytes);
}

/// The B, G, R bytes of pixel (x, y).
inline const uint8_t* pixel(const ImageViewBgr8& v, uint32_t x, uint32_t y) {
  return v.data + static_cast<size_t>(y) * v.step_bytes + 3u * static_cast<size_t>(x);
}

}  // namespace pfh

#endif  // PHOTOFUSE_HOST_CV_BRIDGE_HPP
