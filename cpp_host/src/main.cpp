// photofuse_host: a C++ host of photofuse's C ABI, next to PCL.
//
//   photofuse_host compare-icp --source S.ply --target T.ply [--gt GT.json]
//                              [--max-iterations N] [--no-coarse]
//   photofuse_host make-synthetic --out-dir DIR [--prefix P] [--seed N] [--rotation-deg A]
//                                 [--scale S] [--translation X Y Z]
//   photofuse_host cameras --in PATH [--points P.ply]
//   photofuse_host colorize --mesh M.ply --cameras C --images DIR --out OUT.ply
//                           [--correction off|paper|consensus] [--block N] [--search PX] [--best K]
//   photofuse_host version
//
// Exit codes: 0 success, 1 failure (a file, a registration), 2 usage, 3 ABI mismatch.
#include "cameras.hpp"
#include "colorize.hpp"
#include "compare.hpp"
#include "photofuse.hpp"
#include "synthetic.hpp"

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

namespace {

const char* const kUsage =
    "usage:\n"
    "  photofuse_host compare-icp --source S.ply --target T.ply [--gt GT.json]\n"
    "                             [--init START.json] [--max-iterations N] [--no-coarse]\n"
    "      Registers S onto T with photofuse (C ABI; coarse search unless --no-coarse) and\n"
    "      with PCL's IterativeClosestPoint + TransformationEstimationSVDScale. PCL starts\n"
    "      from a centroid + RMS-radius guess (source centroid onto target centroid, scale =\n"
    "      ratio of RMS radii, identity rotation): it has no coarse search. --max-iterations\n"
    "      caps both (default: photofuse's own default, 50 for PCL). Prints wall time, the\n"
    "      same RMSE/inlier metric for both and, with --gt (photofuse's transform JSON), the\n"
    "      rotation, scale and translation errors. --init START.json starts both methods\n"
    "      from the same transform (photofuse then skips its coarse search).\n"
    "  photofuse_host make-synthetic --out-dir DIR [--prefix P] [--seed N] [--rotation-deg A]\n"
    "                                [--scale S] [--translation X Y Z]\n"
    "      Writes DIR/<P>target.ply, <P>source.ply and <P>gt.json: the tests' problem, whose\n"
    "      source is the target's surface moved by source_from_target = (S, A degrees, X Y Z);\n"
    "      defaults 0.37, 40, (12.5 -7.25 30).\n"
    "  photofuse_host cameras --in PATH [--points P.ply]\n"
    "      Loads a camera set through the C ABI (a COLMAP model folder, a Bundler .out or a\n"
    "      MeshLab .mlp) and prints the count and, per camera, its image, size, focal lengths,\n"
    "      principal point, distortion and centre (-R^T t); with --points, how many of the\n"
    "      PLY's points project inside each image.\n"
    "  photofuse_host colorize --mesh M.ply --cameras C --images DIR --out OUT.ply\n"
    "                          [--correction off|paper|consensus] [--block N] [--search PX] [--best K]\n"
    "      Colours the mesh (loaded with PCL) from the photos (loaded with OpenCV and passed as\n"
    "      pixel views) through the C ABI, with local correction (default consensus), and\n"
    "      writes a binary PLY; prints the vertices seen and the mean displacement applied.\n"
    "  photofuse_host version\n";

int usage_error(const std::string& why) {
  std::cerr << "photofuse_host: " << why << "\n\n" << kUsage;
  return 2;
}

bool parse_u32(const std::string& s, uint32_t& out) {
  if (s.empty() || s.find_first_not_of("0123456789") != std::string::npos || s.size() > 9) return false;
  out = static_cast<uint32_t>(std::stoul(s));
  return true;
}

bool parse_double(const std::string& s, double& out) {
  try {
    size_t n = 0;
    out = std::stod(s, &n);
    return n == s.size();
  } catch (const std::exception&) {
    return false;
  }
}

int compare_icp_main(const std::vector<std::string>& args) {
  std::string source, target, gt, init;
  pfh::CompareOptions options;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    auto value = [&](std::string& out) {
      if (i + 1 >= args.size()) return false;
      out = args[++i];
      return true;
    };
    std::string v;
    if (a == "--source") {
      if (!value(source)) return usage_error("--source needs a file");
    } else if (a == "--target") {
      if (!value(target)) return usage_error("--target needs a file");
    } else if (a == "--gt") {
      if (!value(gt)) return usage_error("--gt needs a file");
    } else if (a == "--init") {
      if (!value(init)) return usage_error("--init needs a file");
    } else if (a == "--max-iterations") {
      if (!value(v) || !parse_u32(v, options.max_iterations) || options.max_iterations == 0)
        return usage_error("--max-iterations needs a positive integer");
    } else if (a == "--no-coarse") {
      options.coarse = false;
    } else if (a == "-h" || a == "--help") {
      std::cout << kUsage;
      return 0;
    } else {
      return usage_error("compare-icp: unknown argument `" + a + "`");
    }
  }
  if (source.empty() || target.empty()) return usage_error("compare-icp needs --source and --target");

  try {
    if (!gt.empty()) options.ground_truth = pfh::read_similarity_json(gt);
    if (!init.empty()) options.initial = pfh::read_similarity_json(init);
    const pfh::Cloud::ConstPtr s = pfh::load_ply(source);
    const pfh::Cloud::ConstPtr t = pfh::load_ply(target);
    std::cout << "photofuse " << pf::version() << " (ABI " << pf_abi_version() << "), source " << source
              << ", target " << target << "\n";
    const pfh::CompareResult r = pfh::compare_icp(s, t, options);
    pfh::print_comparison(std::cout, r);
    if (!r.photofuse.ok) {
      std::cerr << "photofuse_host: photofuse failed: " << r.photofuse.error << "\n";
      return 1;
    }
    if (!r.pcl.ok) std::cerr << "photofuse_host: note: PCL failed: " << r.pcl.error << "\n";
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "photofuse_host: " << e.what() << "\n";
    return 1;
  }
}

int make_synthetic_main(const std::vector<std::string>& args) {
  std::string dir, prefix;
  pfh::SyntheticOptions o;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    const bool has_value = i + 1 < args.size();
    if (a == "--out-dir" && has_value) {
      dir = args[++i];
    } else if (a == "--prefix" && has_value) {
      prefix = args[++i];
    } else if (a == "--rotation-deg" && has_value) {
      if (!parse_double(args[++i], o.rotation_deg)) return usage_error("--rotation-deg needs a number");
    } else if (a == "--scale" && has_value) {
      if (!parse_double(args[++i], o.source_scale) || !(o.source_scale > 0)) return usage_error("--scale needs a number > 0");
    } else if (a == "--translation" && i + 3 < args.size()) {
      for (int k = 0; k < 3; ++k)
        if (!parse_double(args[++i], o.translation[k])) return usage_error("--translation needs three numbers");
    } else if (a == "--seed" && has_value) {
      if (!parse_u32(args[++i], o.seed)) return usage_error("--seed needs a non-negative integer");
    } else {
      return usage_error("make-synthetic: unknown or incomplete argument `" + a + "`");
    }
  }
  if (dir.empty()) return usage_error("make-synthetic needs --out-dir");
  try {
    const pfh::SyntheticCase c = pfh::make_synthetic(o);
    pfh::write_synthetic(c, dir, prefix);
    std::cout << "wrote " << dir << "/" << prefix << "{target.ply,source.ply,gt.json}: " << c.target->size()
              << " target, " << c.source->size() << " source points\n";
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "photofuse_host: " << e.what() << "\n";
    return 1;
  }
}

int cameras_main(const std::vector<std::string>& args) {
  std::string in, points;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    const bool has_value = i + 1 < args.size();
    if (a == "--in" && has_value) {
      in = args[++i];
    } else if (a == "--points" && has_value) {
      points = args[++i];
    } else if (a == "-h" || a == "--help") {
      std::cout << kUsage;
      return 0;
    } else {
      return usage_error("cameras: unknown or incomplete argument `" + a + "`");
    }
  }
  if (in.empty()) return usage_error("cameras needs --in");
  try {
    const pf::CameraSet set = pf::CameraSet::load(in);
    pfh::Cloud::Ptr cloud;
    if (!points.empty()) cloud = pfh::load_ply(points);
    const std::vector<pfh::CameraReport> reports = pfh::report_cameras(set, cloud.get());
    std::optional<size_t> cloud_size;
    if (cloud) cloud_size = cloud->size();
    pfh::print_camera_reports(std::cout, in, set, reports, cloud_size);
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "photofuse_host: " << e.what() << "\n";
    return 1;
  }
}

int colorize_main(const std::vector<std::string>& args) {
  std::string mesh, cameras, images, out;
  // The library's defaults with the local correction on, as `photofuse colorize`.
  pf_projection_params params = pf::default_projection_params();
  params.correction_mode = PF_CORRECTION_MODE_CONSENSUS;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    const bool has_value = i + 1 < args.size();
    if (a == "--correction" && has_value) {
      const std::string m = args[++i];
      if (m == "off") {
        params.correction_mode = PF_CORRECTION_MODE_OFF;
      } else if (m == "paper") {
        params.correction_mode = PF_CORRECTION_MODE_PAPER;
      } else if (m == "consensus") {
        params.correction_mode = PF_CORRECTION_MODE_CONSENSUS;
      } else {
        return usage_error("colorize: --correction `" + m + "`: expected off, paper or consensus");
      }
    } else if ((a == "--block" || a == "--search" || a == "--best") && has_value) {
      const std::string v = args[++i];
      char* end = nullptr;
      const double x = std::strtod(v.c_str(), &end);
      if (end == v.c_str() || *end != '\0' || !(x >= 0.0)) return usage_error("colorize: " + a + " `" + v + "`: expected a number >= 0");
      if (a == "--block") params.correction_block_px = static_cast<size_t>(x);
      if (a == "--search") params.correction_search_px = x;
      if (a == "--best") params.best_k = static_cast<size_t>(x);
    } else if (a == "--mesh" && has_value) {
      mesh = args[++i];
    } else if (a == "--cameras" && has_value) {
      cameras = args[++i];
    } else if (a == "--images" && has_value) {
      images = args[++i];
    } else if (a == "--out" && has_value) {
      out = args[++i];
    } else if (a == "-h" || a == "--help") {
      std::cout << kUsage;
      return 0;
    } else {
      return usage_error("colorize: unknown or incomplete argument `" + a + "`");
    }
  }
  if (mesh.empty() || cameras.empty() || images.empty() || out.empty())
    return usage_error("colorize needs --mesh, --cameras, --images and --out");
  try {
    const pfh::ColorizeMesh m = pfh::load_colorize_mesh(mesh);
    const pf::CameraSet set = pf::CameraSet::load(cameras);
    const std::vector<cv::Mat> photos = pfh::load_photos(set, images);
    const pf::PhotoSet photo_set = pfh::make_photo_set(set, photos);
    const pfh::ColorizeResult r = pfh::colorize(m, photo_set, &params);
    pfh::write_coloured_ply(out, m, r);
    pfh::print_colorize_summary(std::cout, m, r);
    pfh::print_correction_summary(std::cout, params, r);
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "photofuse_host: " << e.what() << "\n";
    return 1;
  }
}

}  // namespace

int main(int argc, char** argv) {
  // The header this program was compiled against must describe the library it loaded.
  if (pf_abi_version() != PF_ABI_VERSION) {
    std::fprintf(stderr,
                 "photofuse_host: ABI mismatch: compiled against photofuse ABI %u (%s) but the loaded "
                 "libphotofuse reports ABI %u (%s); rebuild photofuse_host against the installed library\n",
                 static_cast<unsigned>(PF_ABI_VERSION), PF_VERSION_STRING, static_cast<unsigned>(pf_abi_version()),
                 pf_version_string());
    return 3;
  }
  std::vector<std::string> args(argv + 1, argv + argc);
  if (args.empty()) return usage_error("missing subcommand");
  const std::string cmd = args[0];
  args.erase(args.begin());
  if (cmd == "compare-icp") return compare_icp_main(args);
  if (cmd == "make-synthetic") return make_synthetic_main(args);
  if (cmd == "cameras") return cameras_main(args);
  if (cmd == "colorize") return colorize_main(args);
  if (cmd == "version") {
    std::cout << "photofuse " << pf_version_string() << " (ABI " << pf_abi_version() << ")\n";
    return 0;
  }
  if (cmd == "-h" || cmd == "--help") {
    std::cout << kUsage;
    return 0;
  }
  return usage_error("unknown subcommand `" + cmd + "`");
}
