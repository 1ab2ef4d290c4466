#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <tl/expected.hpp>

#include "usard/core/detection/hog_engine.hpp"
#include "usard/core/diff_drive_odometry.hpp"
#include "usard/core/slam/log_odds_grid.hpp"
#include "usard/core/thermal_blobs.hpp"
#include "usard/core/yaml_schema.hpp"
#include "usard/hal/robot_description.hpp"
#include "usard/hal/sensors.hpp"
#include "usard/hal/sim/scenario.hpp"

namespace usard::daemon {

/// The process exits with this when its configuration is wrong (sysexits.h
/// EX_CONFIG); the systemd unit does not restart on it.
inline constexpr int kExitConfigError = 78;

/// The only config file version this build reads.
inline constexpr int kConfigVersion = 1;

enum class RunMode { kSimulated, kReal };

struct SimulationConfig {
  /// "builtin:<name>", or a scenario file (relative to the config file).
  std::string scenario{"builtin:circle-room"};
  /// The parsed scenario file; null for a built-in scenario.
  std::shared_ptr<const hal::sim::Scenario> scenario_file;
  std::uint64_t seed{1};
  double speed{1.0};        ///< 1 = real time, 0 = as fast as possible
  double duration_s{30.0};  ///< simulated mission length; 0 = no end
  bool exit_at_mission_end{true};
  /// simulation.merge: "lockstep" fuses the simulated streams in time order
  /// whatever the pace (the same seed gives the same results); "real_time"
  /// fuses them as on the robot, never waiting for a late one beyond
  /// fusion.max_sensor_latency_s and placing detections as soon as their
  /// poses are known (hardware-in-the-loop benches, latency measurements;
  /// needs speed > 0, and results then depend on timing).
  bool real_time_merge{false};
};

struct OutputConfig {
  /// The root: each run writes into runs/<run id>/ under it, and the link
  /// `latest` names the newest run's folder.
  std::string directory{"usard-out"};
  /// Every output, the map included, is written this often while the
  /// mission runs [s of wall time]; 0: only on save, SIGHUP, SIGUSR1, the
  /// mission's end and shutdown.
  double autosave_period_s{60.0};
  double trajectory_rate_hz{10.0};
  double max_mission_hours{8.0};  ///< sizes the trajectory log once, at start
  /// usard --record FILE: every raw device sample goes to this ROS1 bag.
  std::string record_path;
  /// The RoboCup "pois" 1.2 report's header and robot column.
  std::string team{"usard"};
  std::string country{"-"};
  std::string robot_name{"usard"};
  /// outputs.anchor: the map origin's latitude, longitude and the heading of
  /// its +x axis (clockwise from true north); map.tif is then in UTM.
  bool has_anchor{false};
  double anchor_latitude_deg{0.0}, anchor_longitude_deg{0.0}, anchor_heading_deg{0.0};
};

struct StatusConfig {
  std::string socket;  ///< empty: $RUNTIME_DIRECTORY/usard.sock, else <outputs>/usard.sock
  int max_clients{64};
  std::size_t max_request_bytes{4096};
  std::size_t max_pending_reply_bytes{1 << 20};
  /// A client that sends nothing for this long is disconnected [s].
  double idle_timeout_s{120.0};
  /// A request line must be complete this long after its first byte [s].
  double partial_line_timeout_s{10.0};
  /// Of max_clients, slots that only root or the daemon's own user may
  /// take; when even those are full, such a client replaces the longest
  /// idle one, so that an operator always gets in.
  int operator_slots{1};
};

/// The visual camera's HOG people detector.
struct PeopleDetectionConfig {
  bool enabled{false};
  detection::HogBackend backend{detection::HogBackend::kAuto};
  std::string model{"default"};                       ///< default (64x128), daimler (48x96), or a model file
  std::shared_ptr<const detection::HogModel> loaded;  ///< `model`, read when the config loads
  int threads{1};
  /// At most this many frames a second by their sample time (0: every
  /// frame): the camera's rate may be more than a detection needs.
  double max_rate_hz{0};
  detection::HogDetectOptions detect;  ///< window step, scale step, hit threshold, object heights
  double nms_iou{0.5};
};

struct DetectionConfig {
  ThermalBlobOptions thermal;
  PeopleDetectionConfig people;
};

/// The world model in the fusion thread (WorldModelFeedOptions).
struct WorldModelConfig {
  bool enabled{true};
  /// The people detector's box spans this many metres of a person.
  double person_box_height_m{1.7};
  /// p_miss: how often each detector misses an object in view (negative evidence).
  double visual_miss_probability{0.85};
  double thermal_miss_probability{0.15};
  /// How far each camera's detector finds what it looks for.
  double visual_detection_range_m{6.0};
  double thermal_detection_range_m{5.0};
  /// A hot spot whose border is hotter than body temperature over this share
  /// is the rim of a hot object, not a person: its score falls to 0 there.
  double thermal_max_hotter_border_share{0.1};
  /// Which cameras' detections the model takes, and whether a miss counts
  /// against an object (off only to measure what each contributes).
  bool use_visual{true};
  bool use_thermal{true};
  bool negative_evidence{true};
  /// Objects from crossing bearing-only rays (BearingTriangulator). Off by
  /// default: on the development scenario it found no victim the model
  /// missed and added false objects among the thermal clutter.
  bool triangulation{false};
  /// Crash safety: every change goes to a journal in <outputs>/state, with
  /// an fsync at this period (the most a power cut loses) and a snapshot
  /// at this one; a start of the same mission resumes from it.
  bool journal{true};
  double journal_fsync_period_s{1.0};
  double snapshot_period_s{30.0};
  /// The map a restart maps on from (state/map-state.bin), at this period
  /// of the daemon's clock and on every save; 0: on saves only.
  double map_state_period_s{10.0};
  bool resume{true};  ///< false (usard --fresh): start a new mission
};

struct FusionConfig {
  double snapshot_rate_hz{20.0};
  double wheel_noise_per_m{0.02};
  /// Real mode: how long fusion waits for a late sensor before it processes
  /// newer samples from the others.
  double max_sensor_latency_s{0.1};
  /// The compass's heading error near iron and steel, as the EKF models it:
  /// standard deviation and correlation time (see EkfOptions).
  /// The noise of one wheel-odometry velocity sample, as the EKF takes it.
  double wheel_speed_sigma_m_s{0.05};
  double wheel_yaw_rate_sigma_rad_s{0.05};
  double compass_bias_deg{0.5};
  double compass_bias_time_s{5.0};
};

/// The SLAM front end and the robot-state EKF in the fusion thread.
struct SlamConfig {
  bool enabled{true};
  double resolution_m{0.05};
  int levels{3};
  double update_distance_m{0.4};
  double update_angle_deg{51.6};  ///< hector's node default, 0.9 rad
  /// Below this match score (mean map probability at the endpoints) the
  /// match is not trusted: localisation is reported lost.
  double min_match_score{0.45};
  /// "mapping" builds the map; "localization" tracks on a saved map and
  /// never changes it, starting from start_pose.
  bool localization_only{false};
  std::string map_file;                          ///< localization: a map_server map.yaml (relative to the config file)
  std::shared_ptr<const slam::LogOddsGrid> map;  ///< loaded from map_file
  double start_x_m{0.0};
  double start_y_m{0.0};
  double start_yaw_deg{0.0};
  /// Localisation: a scan fits the map when this fraction of its endpoints
  /// lands on the map's walls; five misfits in a row are "lost".
  double localization_min_fit{0.6};
  /// Submaps and loop closure in their own thread (mapping only).
  bool loop_closure{true};
  int submap_scans{10};
  /// With loop closure: the front end matches against a map of its own,
  /// two overlapping halves of 2 x matching_scans inserted scans (0: against
  /// the older active submap). 0 by default: on the shared CARMEN logs 25
  /// made the ATE worse (README, SLAM).
  int matching_scans{0};
  int optimize_every_n_nodes{30};
};

struct DaemonConfig {
  std::string source_file;
  int version{kConfigVersion};
  RunMode mode{RunMode::kSimulated};
  std::string log_level{"info"};
  SimulationConfig simulation;
  OutputConfig outputs;
  StatusConfig status;
  DetectionConfig detection;
  FusionConfig fusion;
  WorldModelConfig world_model;
  SlamConfig slam;
  /// robot_description: the file (relative to the config file) as given,
  /// and what it describes; the built-in description where a simulated
  /// mission names none. Never null after loading.
  std::string robot_description_file;
  std::shared_ptr<const hal::RobotDescription> robot{
      std::make_shared<const hal::RobotDescription>(hal::RobotDescription::builtIn())};
  hal::LaserOptions laser;
  hal::VisualCameraOptions visual_camera;
  hal::ThermalCameraOptions thermal_camera;
  hal::ImuOptions imu;
  hal::WheelEncoderOptions wheel_encoders;

  DiffDriveParameters diffDrive() const;
  /// The laser's position and heading on the robot, from the robot description.
  Pose2D laserInRobot() const noexcept;
};

/// One thing wrong with a config file, located as precisely as YAML allows.
using ConfigIssue = schema::Issue;

using ConfigResult = tl::expected<DaemonConfig, std::vector<ConfigIssue>>;

/// Reads and validates a config file. Every problem found is reported, not
/// only the first: unknown keys, wrong types, values out of range, a missing
/// or unsupported version, and settings that contradict each other.
ConfigResult loadConfigFile(const std::string& path);

/// The same, from text (for tests and tools); `file` names it in messages.
ConfigResult loadConfigText(const std::string& text, const std::string& file);

}  // namespace usard::daemon
