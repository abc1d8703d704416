// The ground-truth JSON reader: photofuse's transform format, round trips, and errors.
#include "compare.hpp"
#include "pcl_bridge.hpp"
#include "test_util.hpp"

#include <Eigen/Geometry>

#include <cmath>
#include <stdexcept>

namespace {

std::string error_of(const std::string& text) {
  try {
    pfh::parse_similarity_json(text, "t.json");
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

}  // namespace

int main() {
  // As photofuse's CLI writes it (serde_json pretty), with the optional members.
  const std::string cli = R"({
  "maps": "target_from_source",
  "scale": 2.5e-1,
  "rotation": [
    [0.0, -1.0, 0.0],
    [1.0, 0.0, 0.0],
    [0.0, 0.0, 1.0]
  ],
  "translation": [1.0, -2.0, 3.5],
  "matrix": [[0.0, -0.25, 0.0, 1.0], [0.25, 0.0, 0.0, -2.0], [0.0, 0.0, 0.25, 3.5], [0.0, 0.0, 0.0, 1.0]],
  "rmse": 0.001,
  "fitness": 0.97,
  "iterations": 42,
  "stop_reason": "converged: parameters \"stable\"",
  "extra": {"nested": [true, false, null]}
})";
  const pf_similarity s = pfh::parse_similarity_json(cli);
  EXPECT(s.scale == 0.25 && s.rotation[1] == -1.0 && s.rotation[3] == 1.0 && s.translation[2] == 3.5,
         "parsed scale " << s.scale);

  // Round trip through a file at full precision.
  const Eigen::Matrix3d r = Eigen::AngleAxisd(2.0, Eigen::Vector3d(0.3, 0.4, -0.5).normalized()).toRotationMatrix();
  const pf_similarity t = pfh::make_similarity(1.0 / 0.37, r, Eigen::Vector3d(-33.3, 1e-7, 12345.678));
  pfh::write_similarity_json("gt_json_roundtrip.json", t);
  const pf_similarity u = pfh::read_similarity_json("gt_json_roundtrip.json");
  bool same = u.scale == t.scale;
  for (int i = 0; i < 9; ++i) same = same && u.rotation[i] == t.rotation[i];
  for (int i = 0; i < 3; ++i) same = same && u.translation[i] == t.translation[i];
  EXPECT(same, "bit-exact round trip");

  // Errors name the file and the problem.
  EXPECT(error_of(R"({"scale": 1})").find("rotation") != std::string::npos, error_of(R"({"scale": 1})"));
  EXPECT(error_of(R"({"scale": 1, "rotation": [[1,0,0],[0,1,0],[0,0,2]], "translation": [0,0,0]})")
                 .find("orthonormal") != std::string::npos,
         "non-orthonormal");
  EXPECT(error_of(R"({"scale": -1, "rotation": [[1,0,0],[0,1,0],[0,0,1]], "translation": [0,0,0]})")
                 .find("scale") != std::string::npos,
         "negative scale");
  EXPECT(error_of(R"({"scale": 1, "rotation": [[1,0,0],[0,1,0],[0,0,1]], "translation": [0,0]})")
                 .find("translation") != std::string::npos,
         "short translation");
  EXPECT(error_of(R"({"scale": 1,})").find("t.json: invalid JSON at byte") == 0, error_of(R"({"scale": 1,})"));
  EXPECT(error_of("[1, 2, 3]").find("object") != std::string::npos, "top level array");
  EXPECT(error_of("{\"scale\": 01}").find("invalid JSON") != std::string::npos, "leading zero");
  bool threw = false;
  try {
    pfh::read_similarity_json("does_not_exist.json");
  } catch (const std::runtime_error& e) {
    threw = std::string(e.what()).find("does_not_exist.json") != std::string::npos;
  }
  EXPECT(threw, "missing file");
  return pft::finish("gt_json");
}
