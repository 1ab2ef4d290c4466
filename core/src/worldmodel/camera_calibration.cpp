#include "usard/core/worldmodel/camera_calibration.hpp"

#include <cmath>
#include <fstream>
#include <sstream>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

namespace usard::worldmodel {
namespace {

/// A matrix as either file writes it: {rows, cols, data} (ROS), the same
/// with OpenCV's !!opencv-matrix tag and dt, or (OpenCV's older writers) a
/// plain sequence.
bool readMatrix(schema::Context& ctx, const YAML::Node& root, const char* key, std::vector<double>& out) {
  const YAML::Node node = root[key];
  if (!node.IsDefined() || node.IsNull()) {
    ctx.report(root, key, "missing (a calibrated camera needs it)");
    return false;
  }
  // Bound by construction: a YAML::Node assigned to would overwrite the
  // node it refers to.
  const YAML::Node data = node.IsMap() ? node["data"] : node;
  std::size_t rows = 0;
  std::size_t cols = 0;
  if (node.IsMap()) {
    try {
      rows = node["rows"].IsDefined() ? node["rows"].as<std::size_t>() : 0;
      cols = node["cols"].IsDefined() ? node["cols"].as<std::size_t>() : 0;
    } catch (const YAML::Exception&) {
      ctx.report(node, key, "rows and cols must be whole numbers");
      return false;
    }
    if (node["dt"].IsDefined() && node["dt"].IsScalar()) {
      const std::string dt = node["dt"].Scalar();
      if (dt != "d" && dt != "f") {
        ctx.report(node["dt"], std::string(key) + ".dt", fmt::format("'{}': only d and f matrices are read", dt));
        return false;
      }
    }
  }
  if (!data.IsDefined() || !data.IsSequence()) {  // IsDefined first: the others throw on a missing key
    ctx.report(node, std::string(key) + (node.IsMap() ? ".data" : ""), "expected a sequence of numbers");
    return false;
  }
  out.clear();
  for (const YAML::Node& v : data) {
    double x = 0.0;
    if (!v.IsScalar() || !YAML::convert<double>::decode(v, x) || !std::isfinite(x)) {
      ctx.report(v, std::string(key) + ".data", "expected finite numbers");
      return false;
    }
    out.push_back(x);
  }
  if (rows > 0 && cols > 0 && rows * cols != out.size()) {
    ctx.report(node, std::string(key) + ".data", fmt::format("{} numbers for a {}x{} matrix", out.size(), rows, cols));
    return false;
  }
  return true;
}

CalibrationResult readCalibration(schema::Context& ctx, const YAML::Node& root);

}  // namespace

CalibrationResult parseCameraCalibration(std::string_view text, const std::string& file) {
  schema::Context ctx{file, {}};
  std::string document(text);
  // OpenCV's FileStorage starts with "%YAML:1.0", which is not YAML 1.x
  // syntax: read the rest as the YAML it is.
  if (document.rfind("%YAML:", 0) == 0) document[0] = '#';
  YAML::Node root;
  try {
    root = YAML::Load(document);
  } catch (const YAML::Exception& e) {
    ctx.report(e.mark, "", fmt::format("not YAML: {}", e.msg));
    return tl::unexpected(std::move(ctx.issues));
  }
  if (!root.IsMap()) {
    ctx.report(root, "", "expected a camera calibration (ROS camera_info or OpenCV FileStorage YAML)");
    return tl::unexpected(std::move(ctx.issues));
  }
  try {
    return readCalibration(ctx, root);
  } catch (const YAML::Exception& e) {  // no input may throw out of the parser
    ctx.report(e.mark, "", fmt::format("malformed: {}", e.msg));
    return tl::unexpected(std::move(ctx.issues));
  }
}

namespace {
CalibrationResult readCalibration(schema::Context& ctx, const YAML::Node& root) {
  CameraModel m;
  schema::Section s(ctx, root, "", root.Mark());
  s.integer("image_width", m.width, {1, 100000, "px"}, true);
  s.integer("image_height", m.height, {1, 100000, "px"}, true);
  std::string model = "plumb_bob";
  if (s.has("distortion_model")) s.string("distortion_model", model, {"plumb_bob"});
  std::vector<double> k;
  if (readMatrix(ctx, root, "camera_matrix", k)) {
    if (k.size() != 9) {
      ctx.report(root["camera_matrix"], "camera_matrix", fmt::format("{} numbers, a camera matrix has 9", k.size()));
    } else if (!(k[0] > 0.0 && k[4] > 0.0) || k[1] != 0.0 || k[3] != 0.0 || k[6] != 0.0 || k[7] != 0.0 || k[8] != 1.0) {
      ctx.report(root["camera_matrix"], "camera_matrix",
                 "expected [fx 0 cx; 0 fy cy; 0 0 1] with fx, fy > 0 (no skew)");
    } else {
      m.fx = k[0];
      m.cx = k[2];
      m.fy = k[4];
      m.cy = k[5];
    }
  }
  std::vector<double> d;
  if (readMatrix(ctx, root, "distortion_coefficients", d)) {
    if (d.size() == 4 || d.size() == 5) {
      for (std::size_t i = 0; i < d.size(); ++i) m.distortion[i] = d[i];
    } else {
      ctx.report(root["distortion_coefficients"], "distortion_coefficients",
                 fmt::format("{} coefficients: the plumb-bob model has 4 or 5 (k1, k2, p1, p2, k3)", d.size()));
    }
  }
  // The rest (camera_name, rectification_matrix, projection_matrix,
  // OpenCV's calibration statistics) belongs to the tools that wrote it.
  if (!ctx.issues.empty()) return tl::unexpected(std::move(ctx.issues));
  return m;
}
}  // namespace

CalibrationResult loadCameraCalibration(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    return tl::unexpected(std::vector<schema::Issue>{{path, 0, 0, "", "cannot read the camera calibration file"}});
  }
  std::ostringstream text;
  text << in.rdbuf();
  return parseCameraCalibration(text.str(), path);
}

}  // namespace usard::worldmodel
