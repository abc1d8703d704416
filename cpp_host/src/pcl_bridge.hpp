// pcl_bridge.hpp: PCL/Eigen <-> photofuse C types, without copying point data.
//
//  - view_of(cloud): a pf_points over a pcl::PointCloud's own storage. pcl::PointXYZ is
//    16 bytes (x, y, z, padding), so the view is F32 with stride sizeof(PointT). It borrows
//    the cloud: do not resize the cloud while the view is in use.
//  - pf_similarity stores rotation row-major (rotation[3*r + c] = R(r, c)); Eigen matrices
//    are column-major by default, so conversions go through an explicit RowMajor map, never
//    through .data() of a column-major matrix.
#ifndef PHOTOFUSE_HOST_PCL_BRIDGE_HPP
#define PHOTOFUSE_HOST_PCL_BRIDGE_HPP

#include <photofuse.h>

#include <Eigen/Core>
#include <Eigen/LU>
#include <Eigen/SVD>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <cmath>
#include <cstddef>
#include <type_traits>

namespace pfh {

/// A borrowed pf_points view of any PCL point type whose x, y, z are consecutive floats.
template <typename PointT>
pf_points view_of(const pcl::PointCloud<PointT>& cloud) {
  static_assert(std::is_same_v<decltype(PointT::x), float> && std::is_same_v<decltype(PointT::z), float>,
                "view_of needs float x, y, z");
  static_assert(sizeof(PointT) >= 3 * sizeof(float), "point type too small");
  pf_points v{};
  v.data = cloud.empty() ? nullptr : static_cast<const void*>(&cloud.points[0].x);
  v.count = cloud.size();
  v.stride_bytes = sizeof(PointT);
  v.scalar_type = PF_SCALAR_TYPE_F32;
  return v;
}

/// The similarity as a 4x4 homogeneous matrix (top-left block scale * R).
inline Eigen::Matrix4d to_matrix4d(const pf_similarity& s) {
  const Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> r(s.rotation);
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = s.scale * r;
  m.topRightCorner<3, 1>() = Eigen::Vector3d(s.translation[0], s.translation[1], s.translation[2]);
  return m;
}

inline Eigen::Matrix4f to_matrix4f(const pf_similarity& s) { return to_matrix4d(s).cast<float>(); }

/// The rotation of a similarity as an Eigen matrix.
inline Eigen::Matrix3d rotation_of(const pf_similarity& s) {
  return Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(s.rotation);
}

/// Splits a 4x4 similarity matrix: scale = cbrt(det of the 3x3 block), rotation = the
/// nearest rotation (SVD) to block / scale. Exact for an exact similarity; for a matrix
/// carrying float round-off it returns a rotation that pf_register accepts as `initial`.
template <typename Derived>
pf_similarity similarity_from_matrix(const Eigen::MatrixBase<Derived>& m4) {
  const Eigen::Matrix4d m = m4.template cast<double>();
  const Eigen::Matrix3d a = m.topLeftCorner<3, 3>();
  const double scale = std::cbrt(a.determinant());
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(a / scale, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d r = svd.matrixU() * svd.matrixV().transpose();
  if (r.determinant() < 0) {  // a reflection: flip the weakest axis
    Eigen::Matrix3d u = svd.matrixU();
    u.col(2) *= -1.0;
    r = u * svd.matrixV().transpose();
  }
  pf_similarity s{};
  s.scale = scale;
  Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(s.rotation) = r;
  for (int i = 0; i < 3; ++i) s.translation[i] = m(i, 3);
  return s;
}

/// A similarity from parts.
inline pf_similarity make_similarity(double scale, const Eigen::Matrix3d& r, const Eigen::Vector3d& t) {
  pf_similarity s{};
  s.scale = scale;
  Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(s.rotation) = r;
  for (int i = 0; i < 3; ++i) s.translation[i] = t[i];
  return s;
}

/// x' = scale * R * x + t.
inline Eigen::Vector3d apply(const pf_similarity& s, const Eigen::Vector3d& x) {
  return s.scale * (rotation_of(s) * x) + Eigen::Vector3d(s.translation[0], s.translation[1], s.translation[2]);
}

/// The inverse similarity.
inline pf_similarity inverse(const pf_similarity& s) {
  const Eigen::Matrix3d rt = rotation_of(s).transpose();
  const Eigen::Vector3d t(s.translation[0], s.translation[1], s.translation[2]);
  return make_similarity(1.0 / s.scale, rt, -(rt * t) / s.scale);
}

}  // namespace pfh

#endif  // PHOTOFUSE_HOST_PCL_BRIDGE_HPP
