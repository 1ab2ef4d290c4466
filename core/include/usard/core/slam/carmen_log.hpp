#pragma once

#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "usard/core/error.hpp"
#include "usard/core/pose.hpp"

namespace usard::slam {

/// One FLASER (front) or RLASER (rear) message: a 180-degree sweep.
struct CarmenLaserScan {
  double time_s{0.0};  ///< ipc_timestamp
  std::vector<float> ranges_m;
  Pose2D pose;      ///< the laser pose the log was corrected to (or odometry)
  Pose2D odometry;  ///< the robot's odometry at the scan
  bool rear{false};
};

/// One ODOM message.
struct CarmenOdometry {
  double time_s{0.0};
  Pose2D pose;
  double translational_velocity{0.0};
  double rotational_velocity{0.0};
};

struct CarmenLog {
  std::vector<CarmenLaserScan> scans;
  std::vector<CarmenOdometry> odometry;
  std::map<std::string, std::string> params;
  /// Message types the reader does not use (RAWLASER1, NMEA-GGA, ...), by name.
  std::map<std::string, std::size_t> skipped;
  /// The last line was cut off (no newline, not parseable); all before it is kept.
  bool truncated_tail{false};
};

/// Parses a CARMEN text log. A malformed FLASER/RLASER/ODOM/PARAM line is an
/// error naming `source` and the line; a last line cut off mid-write is
/// dropped and flagged, keeping everything before it.
[[nodiscard]] Expected<CarmenLog> parseCarmenLog(std::string_view text, std::string_view source);

/// Beam angles of a CARMEN front laser (CARMEN's own convention): steps of
/// 180/(n-1) degrees for an odd count n, 180/n for an even one, centred.
struct CarmenBeamGeometry {
  double angle_min_rad;
  double angle_increment_rad;
};
[[nodiscard]] CarmenBeamGeometry carmenBeamGeometry(std::size_t beams) noexcept;

}  // namespace usard::slam
