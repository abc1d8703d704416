#include "compare.hpp"

#include "pcl_bridge.hpp"
#include "photofuse.hpp"

#include <pcl/io/ply_io.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/registration/icp.h>
#include <pcl/registration/transformation_estimation_svd_scale.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <utility>
#include <vector>

namespace pfh {

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// PCL's ICP keeps its iteration count protected; this exposes it.
class CountingIcp : public pcl::IterativeClosestPoint<pcl::PointXYZ, pcl::PointXYZ> {
public:
  int iterations() const { return nr_iterations_; }
};

const char* convergence_state_str(pcl::registration::DefaultConvergenceCriteria<float>::ConvergenceState s) {
  using C = pcl::registration::DefaultConvergenceCriteria<float>;
  switch (s) {
    case C::CONVERGENCE_CRITERIA_NOT_CONVERGED: return "not converged";
    case C::CONVERGENCE_CRITERIA_ITERATIONS: return "max iterations";
    case C::CONVERGENCE_CRITERIA_TRANSFORM: return "converged (transformation epsilon)";
    case C::CONVERGENCE_CRITERIA_ABS_MSE: return "converged (absolute MSE)";
    case C::CONVERGENCE_CRITERIA_REL_MSE: return "converged (relative MSE)";
    case C::CONVERGENCE_CRITERIA_NO_CORRESPONDENCES: return "no correspondences";
    case C::CONVERGENCE_CRITERIA_FAILURE_AFTER_MAX_ITERATIONS: return "failure after max iterations";
  }
  return "unknown";
}

bool is_valid_similarity(const pf_similarity& s) {
  if (!(std::isfinite(s.scale) && s.scale > 0)) return false;
  for (double v : s.rotation)
    if (!std::isfinite(v)) return false;
  for (double v : s.translation)
    if (!std::isfinite(v)) return false;
  return true;
}

// ---- a small JSON reader: enough for the transform files ----------------------------------

struct Json {
  enum Kind { Null, Bool, Number, String, Array, Object } kind = Null;
  bool boolean = false;
  double number = 0;
  std::string text;
  std::vector<Json> items;
  std::vector<std::pair<std::string, Json>> members;

  const Json* find(const std::string& key) const {
    for (const auto& m : members)
      if (m.first == key) return &m.second;
    return nullptr;
  }
};

class JsonParser {
public:
  JsonParser(const std::string& s, const std::string& what) : s_(s), what_(what) {}

  Json parse_document() {
    Json v = value(0);
    skip_ws();
    if (i_ != s_.size()) fail("trailing characters after the JSON value");
    return v;
  }

private:
  [[noreturn]] void fail(const std::string& why) const {
    throw std::runtime_error(what_ + ": invalid JSON at byte " + std::to_string(i_) + ": " + why);
  }
  void skip_ws() {
    while (i_ < s_.size() && (s_[i_] == ' ' || s_[i_] == '\t' || s_[i_] == '\n' || s_[i_] == '\r')) ++i_;
  }
  bool eat(char c) {
    skip_ws();
    if (i_ < s_.size() && s_[i_] == c) {
      ++i_;
      return true;
    }
    return false;
  }
  void expect(char c) {
    if (!eat(c)) fail(std::string("expected '") + c + "'");
  }
  bool literal(const char* word) {
    size_t n = std::char_traits<char>::length(word);
    if (s_.compare(i_, n, word) == 0) {
      i_ += n;
      return true;
    }
    return false;
  }

  Json value(int depth) {
    if (depth > 64) fail("nested too deeply");
    skip_ws();
    if (i_ >= s_.size()) fail("unexpected end of input");
    Json v;
    char c = s_[i_];
    if (c == '{') {
      ++i_;
      v.kind = Json::Object;
      if (eat('}')) return v;
      do {
        skip_ws();
        if (i_ >= s_.size() || s_[i_] != '"') fail("expected a member name");
        std::string key = string_body();
        expect(':');
        v.members.emplace_back(std::move(key), value(depth + 1));
      } while (eat(','));
      expect('}');
    } else if (c == '[') {
      ++i_;
      v.kind = Json::Array;
      if (eat(']')) return v;
      do {
        v.items.push_back(value(depth + 1));
      } while (eat(','));
      expect(']');
    } else if (c == '"') {
      v.kind = Json::String;
      v.text = string_body();
    } else if (literal("true")) {
      v.kind = Json::Bool;
      v.boolean = true;
    } else if (literal("false")) {
      v.kind = Json::Bool;
    } else if (literal("null")) {
      v.kind = Json::Null;
    } else {
      v.kind = Json::Number;
      v.number = number();
    }
    return v;
  }

  std::string string_body() {
    ++i_;  // opening quote
    std::string out;
    while (true) {
      if (i_ >= s_.size()) fail("unterminated string");
      char c = s_[i_++];
      if (c == '"') return out;
      if (static_cast<unsigned char>(c) < 0x20) fail("control character in a string");
      if (c != '\\') {
        out += c;
        continue;
      }
      if (i_ >= s_.size()) fail("unterminated escape");
      char e = s_[i_++];
      switch (e) {
        case '"': out += '"'; break;
        case '\\': out += '\\'; break;
        case '/': out += '/'; break;
        case 'b': out += '\b'; break;
        case 'f': out += '\f'; break;
        case 'n': out += '\n'; break;
        case 'r': out += '\r'; break;
        case 't': out += '\t'; break;
        case 'u':  // keys and values here are ASCII; keep a placeholder for anything else
          if (i_ + 4 > s_.size()) fail("short \\u escape");
          i_ += 4;
          out += '?';
          break;
        default: fail("unknown escape");
      }
    }
  }

  double number() {
    // JSON grammar: -?(0|[1-9][0-9]*)(\.[0-9]+)?([eE][+-]?[0-9]+)?
    size_t start = i_;
    auto digits = [&] {
      size_t d = i_;
      while (i_ < s_.size() && s_[i_] >= '0' && s_[i_] <= '9') ++i_;
      return i_ > d;
    };
    if (i_ < s_.size() && s_[i_] == '-') ++i_;
    if (i_ + 1 < s_.size() && s_[i_] == '0' && s_[i_ + 1] >= '0' && s_[i_ + 1] <= '9') fail("leading zero");
    if (!digits()) fail("expected a value");
    if (i_ < s_.size() && s_[i_] == '.') {
      ++i_;
      if (!digits()) fail("expected digits after '.'");
    }
    if (i_ < s_.size() && (s_[i_] == 'e' || s_[i_] == 'E')) {
      ++i_;
      if (i_ < s_.size() && (s_[i_] == '+' || s_[i_] == '-')) ++i_;
      if (!digits()) fail("expected exponent digits");
    }
    std::istringstream in(s_.substr(start, i_ - start));
    in.imbue(std::locale::classic());
    double v = 0;
    in >> v;
    if (in.fail()) fail("number out of range");
    return v;
  }

  const std::string& s_;
  const std::string& what_;
  size_t i_ = 0;
};

std::vector<double> numbers_of(const Json* v, size_t n, const std::string& what, const char* name) {
  if (!v) throw std::runtime_error(what + ": missing member `" + name + "`");
  if (v->kind != Json::Array || v->items.size() != n)
    throw std::runtime_error(what + ": `" + name + "` must be an array of " + std::to_string(n) + " numbers");
  std::vector<double> out;
  for (const auto& x : v->items) {
    if (x.kind != Json::Number)
      throw std::runtime_error(what + ": `" + name + "` must be an array of " + std::to_string(n) + " numbers");
    out.push_back(x.number);
  }
  return out;
}

}  // namespace

// ---- geometry helpers ----------------------------------------------------------------------

double bbox_diagonal(const Cloud& cloud) {
  if (cloud.empty()) return 0;
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  for (const auto& p : cloud.points) {
    const Eigen::Vector3d q(p.x, p.y, p.z);
    lo = lo.cwiseMin(q);
    hi = hi.cwiseMax(q);
  }
  return (hi - lo).norm();
}

Eigen::Vector3d centroid(const Cloud& cloud) {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& p : cloud.points) c += Eigen::Vector3d(p.x, p.y, p.z);
  return cloud.empty() ? c : Eigen::Vector3d(c / static_cast<double>(cloud.size()));
}

static double rms_radius(const Cloud& cloud, const Eigen::Vector3d& c) {
  double sum = 0;
  for (const auto& p : cloud.points) sum += (Eigen::Vector3d(p.x, p.y, p.z) - c).squaredNorm();
  return std::sqrt(sum / static_cast<double>(std::max<size_t>(cloud.size(), 1)));
}

pf_similarity centroid_rms_guess(const Cloud& source, const Cloud& target) {
  const Eigen::Vector3d cs = centroid(source), ct = centroid(target);
  const double rs = rms_radius(source, cs), rt = rms_radius(target, ct);
  const double s = rs > 0 ? rt / rs : 1.0;
  return make_similarity(s, Eigen::Matrix3d::Identity(), ct - s * cs);
}

static Accuracy evaluate_with(const Cloud& source, const pcl::KdTreeFLANN<pcl::PointXYZ>& tree,
                              const pf_similarity& t, double inlier_distance) {
  Accuracy a;
  std::vector<int> idx(1);
  std::vector<float> d2(1);
  double sum = 0;
  for (const auto& p : source.points) {
    const Eigen::Vector3d q = apply(t, Eigen::Vector3d(p.x, p.y, p.z));
    pcl::PointXYZ qp(static_cast<float>(q.x()), static_cast<float>(q.y()), static_cast<float>(q.z()));
    if (tree.nearestKSearch(qp, 1, idx, d2) != 1) continue;
    const auto& n = tree.getInputCloud()->points[static_cast<size_t>(idx[0])];
    const double dist2 = (q - Eigen::Vector3d(n.x, n.y, n.z)).squaredNorm();  // in double
    if (dist2 <= inlier_distance * inlier_distance) {
      sum += dist2;
      ++a.inliers;
    }
  }
  a.inlier_fraction = source.empty() ? 0 : static_cast<double>(a.inliers) / static_cast<double>(source.size());
  a.rmse = a.inliers ? std::sqrt(sum / static_cast<double>(a.inliers)) : std::numeric_limits<double>::quiet_NaN();
  return a;
}

Accuracy evaluate(const Cloud& source, const Cloud& target, const pf_similarity& t, double inlier_distance) {
  pcl::KdTreeFLANN<pcl::PointXYZ> tree;
  tree.setInputCloud(target.makeShared());
  return evaluate_with(source, tree, t, inlier_distance);
}

GtError gt_error(const pf_similarity& est, const pf_similarity& truth, const Eigen::Vector3d& c, double diag) {
  GtError e;
  const Eigen::Matrix3d d = rotation_of(est) * rotation_of(truth).transpose();
  // atan2 of sin and cos of the angle: accurate for small angles too.
  const Eigen::Vector3d axis(d(2, 1) - d(1, 2), d(0, 2) - d(2, 0), d(1, 0) - d(0, 1));
  e.rotation_deg = std::atan2(0.5 * axis.norm(), 0.5 * (d.trace() - 1.0)) * 180.0 / M_PI;
  e.scale_pct = std::abs(est.scale / truth.scale - 1.0) * 100.0;
  e.translation_pct = (apply(est, c) - apply(truth, c)).norm() / diag * 100.0;
  return e;
}

// ---- the comparison ------------------------------------------------------------------------

CompareResult compare_icp(const Cloud::ConstPtr& source, const Cloud::ConstPtr& target, const CompareOptions& o) {
  if (!source || !target || source->empty() || target->empty())
    throw std::runtime_error("compare_icp: both clouds must be non-empty");
  CompareResult r;
  r.source_points = source->size();
  r.target_points = target->size();
  r.target_diagonal = bbox_diagonal(*target);
  r.source_centroid = centroid(*source);
  const double inlier_distance = o.inlier_fraction_of_diagonal * r.target_diagonal;

  // photofuse through the C ABI, on views of the PCL clouds (no copy on this side).
  r.photofuse.name = o.initial ? "photofuse (C ABI, from --init)"
                     : o.coarse ? "photofuse (C ABI, coarse search)"
                                : "photofuse (C ABI, from identity)";
  {
    pf_icp_params params = pf_icp_params_default();
    params.coarse_alignment = o.coarse;
    if (o.max_iterations) params.max_iterations = o.max_iterations;
    const pf_points sv = view_of(*source), tv = view_of(*target);
    const auto t0 = Clock::now();
    try {
      const pf_icp_result res = pf::register_points(sv, tv, &params, o.initial ? &*o.initial : nullptr);
      r.photofuse.seconds = seconds_since(t0);
      r.photofuse.ok = true;
      r.photofuse.target_from_source = res.target_from_source;
      r.photofuse.iterations = res.iterations;
      std::ostringstream s;
      s << pf::stop_reason_str(res.stop_reason) << "; own rmse " << res.rmse << ", fitness " << res.fitness
        << (res.scale_at_bound ? ", scale at bound" : "");
      r.photofuse.stop = s.str();
    } catch (const pf::Error& e) {
      r.photofuse.seconds = seconds_since(t0);
      r.photofuse.error = e.what();
    }
  }

  // PCL: point-to-point ICP with the SVD+scale estimator, from the centroid/RMS guess.
  r.pcl_start = o.initial ? *o.initial : centroid_rms_guess(*source, *target);
  r.pcl.name = "pcl::IterativeClosestPoint + TransformationEstimationSVDScale";
  {
    using Te = pcl::registration::TransformationEstimationSVDScale<pcl::PointXYZ, pcl::PointXYZ>;
    CountingIcp icp;
    icp.setTransformationEstimation(Te::Ptr(new Te));
    icp.setMaximumIterations(static_cast<int>(o.max_iterations ? o.max_iterations : o.pcl_default_iterations));
    icp.setMaxCorrespondenceDistance(o.pcl_max_correspondence_fraction * r.target_diagonal);
    icp.setTransformationEpsilon(o.pcl_transformation_epsilon);
    const Eigen::Matrix4f guess = to_matrix4f(r.pcl_start);
    Cloud aligned;
    const auto t0 = Clock::now();
    try {
      icp.setInputSource(source);
      icp.setInputTarget(target);
      icp.align(aligned, guess);
      r.pcl.seconds = seconds_since(t0);
      r.pcl.iterations = static_cast<uint32_t>(icp.iterations());
      const pf_similarity t = similarity_from_matrix(icp.getFinalTransformation());
      std::ostringstream s;
      s << convergence_state_str(icp.getConvergeCriteria()->getConvergenceState())
        << (icp.hasConverged() ? "" : " (hasConverged() false)");
      r.pcl.stop = s.str();
      if (is_valid_similarity(t)) {
        r.pcl.ok = true;
        r.pcl.target_from_source = t;
      } else {
        r.pcl.error = "PCL returned a transform that is not a similarity (scale <= 0 or non-finite)";
      }
    } catch (const std::exception& e) {
      r.pcl.seconds = seconds_since(t0);
      r.pcl.error = e.what();
    }
  }

  pcl::KdTreeFLANN<pcl::PointXYZ> tree;
  tree.setInputCloud(target);
  for (MethodResult* m : {&r.photofuse, &r.pcl}) {
    if (!m->ok) continue;
    m->accuracy = evaluate_with(*source, tree, m->target_from_source, inlier_distance);
    if (o.ground_truth)
      m->gt = gt_error(m->target_from_source, *o.ground_truth, r.source_centroid, r.target_diagonal);
  }
  return r;
}

static void print_similarity(std::ostream& out, const pf_similarity& s) {
  out << "scale " << s.scale << ", rotation [" << s.rotation[0] << " " << s.rotation[1] << " " << s.rotation[2]
      << "; " << s.rotation[3] << " " << s.rotation[4] << " " << s.rotation[5] << "; " << s.rotation[6] << " "
      << s.rotation[7] << " " << s.rotation[8] << "], translation [" << s.translation[0] << " " << s.translation[1]
      << " " << s.translation[2] << "]";
}

void print_comparison(std::ostream& out, const CompareResult& r) {
  const auto flags = out.flags();
  const auto prec = out.precision();
  out << std::setprecision(6);
  out << "clouds: source " << r.source_points << " points, target " << r.target_points
      << " points, target bbox diagonal " << r.target_diagonal << "\n";
  out << "metric (same for both): source points mapped by the estimate, nearest target point "
         "(pcl::KdTreeFLANN), inliers within 2% of the target diagonal; rmse over inliers\n";
  out << "PCL start (centroids + RMS radii, identity rotation): ";
  print_similarity(out, r.pcl_start);
  out << "\n";
  for (const MethodResult* m : {&r.photofuse, &r.pcl}) {
    out << "\n" << m->name << "\n";
    out << "  time            " << std::fixed << std::setprecision(3) << m->seconds << " s\n" << std::defaultfloat
        << std::setprecision(6);
    if (!m->ok) {
      out << "  FAILED          " << m->error << "\n";
      continue;
    }
    out << "  iterations      " << m->iterations << " (" << m->stop << ")\n";
    out << "  rmse            " << m->accuracy.rmse << " (inliers " << std::fixed << std::setprecision(1)
        << 100.0 * m->accuracy.inlier_fraction << " %)\n"
        << std::defaultfloat << std::setprecision(6);
    if (m->gt) {
      out << "  rotation error  " << m->gt->rotation_deg << " deg\n";
      out << "  scale error     " << m->gt->scale_pct << " %\n";
      out << "  translation err " << m->gt->translation_pct << " % of the target diagonal (at the source centroid)\n";
    }
    out << "  target_from_source: ";
    print_similarity(out, m->target_from_source);
    out << "\n";
  }
  // One line per method for scripts: key=value.
  out << "\n";
  for (const MethodResult* m : {&r.photofuse, &r.pcl}) {
    out << "summary method=" << (m == &r.photofuse ? "photofuse" : "pcl") << " ok=" << (m->ok ? 1 : 0)
        << " time_s=" << m->seconds;
    if (m->ok) {
      out << " iterations=" << m->iterations << " rmse=" << m->accuracy.rmse
          << " inlier_fraction=" << m->accuracy.inlier_fraction;
      if (m->gt)
        out << " rotation_deg=" << m->gt->rotation_deg << " scale_pct=" << m->gt->scale_pct
            << " translation_pct=" << m->gt->translation_pct;
    }
    out << "\n";
  }
  out.flags(flags);
  out.precision(prec);
}

// ---- files ---------------------------------------------------------------------------------

Cloud::Ptr load_ply(const std::string& path) {
  Cloud::Ptr cloud(new Cloud);
  if (!std::ifstream(path).good()) throw std::runtime_error(path + ": cannot open file");
  if (pcl::io::loadPLYFile<pcl::PointXYZ>(path, *cloud) < 0)
    throw std::runtime_error(path + ": pcl::io::loadPLYFile failed (not a PLY file with x, y, z?)");
  const size_t before = cloud->size();
  auto finite = [](const pcl::PointXYZ& p) { return std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z); };
  cloud->points.erase(std::remove_if(cloud->points.begin(), cloud->points.end(), [&](const pcl::PointXYZ& p) {
                        return !finite(p);
                      }),
                      cloud->points.end());
  cloud->width = static_cast<uint32_t>(cloud->points.size());
  cloud->height = 1;
  cloud->is_dense = true;
  if (cloud->size() != before)
    std::cerr << path << ": dropped " << before - cloud->size() << " points with non-finite coordinates\n";
  if (cloud->empty()) throw std::runtime_error(path + ": no points");
  return cloud;
}

pf_similarity parse_similarity_json(const std::string& text, const std::string& what) {
  const Json doc = JsonParser(text, what).parse_document();
  if (doc.kind != Json::Object) throw std::runtime_error(what + ": the top level must be an object");
  const Json* scale = doc.find("scale");
  if (!scale || scale->kind != Json::Number) throw std::runtime_error(what + ": missing number `scale`");
  const Json* rot = doc.find("rotation");
  if (!rot || rot->kind != Json::Array || rot->items.size() != 3)
    throw std::runtime_error(what + ": `rotation` must be three rows of three numbers");
  pf_similarity s{};
  s.scale = scale->number;
  for (size_t r = 0; r < 3; ++r) {
    const auto row = numbers_of(&rot->items[r], 3, what, "rotation");
    for (size_t c = 0; c < 3; ++c) s.rotation[3 * r + c] = row[c];
  }
  const auto t = numbers_of(doc.find("translation"), 3, what, "translation");
  for (size_t i = 0; i < 3; ++i) s.translation[i] = t[i];
  const Eigen::Matrix3d rm = rotation_of(s);
  if (!is_valid_similarity(s) || (rm * rm.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-6 ||
      std::abs(rm.determinant() - 1.0) > 1e-6)
    throw std::runtime_error(what + ": not a similarity: `scale` must be finite and > 0, `rotation` orthonormal "
                                    "with determinant +1 (to 1e-6), `translation` finite");
  return s;
}

pf_similarity read_similarity_json(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot open file");
  std::ostringstream buf;
  buf << in.rdbuf();
  return parse_similarity_json(buf.str(), path);
}

void write_similarity_json(const std::string& path, const pf_similarity& s) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw std::runtime_error(path + ": cannot create file");
  out.imbue(std::locale::classic());
  out << std::setprecision(17);
  const Eigen::Matrix4d m = to_matrix4d(s);
  out << "{\n  \"maps\": \"target_from_source\",\n  \"scale\": " << s.scale << ",\n  \"rotation\": [\n";
  for (int r = 0; r < 3; ++r)
    out << "    [" << s.rotation[3 * r] << ", " << s.rotation[3 * r + 1] << ", " << s.rotation[3 * r + 2] << "]"
        << (r < 2 ? ",\n" : "\n");
  out << "  ],\n  \"translation\": [" << s.translation[0] << ", " << s.translation[1] << ", " << s.translation[2]
      << "],\n  \"matrix\": [\n";
  for (int r = 0; r < 4; ++r)
    out << "    [" << m(r, 0) << ", " << m(r, 1) << ", " << m(r, 2) << ", " << m(r, 3) << "]" << (r < 3 ? ",\n" : "\n");
  out << "  ]\n}\n";
  if (!out.flush()) throw std::runtime_error(path + ": write failed");
}

}  // namespace pfh
