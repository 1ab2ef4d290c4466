#pragma once

#include <nlohmann/json.hpp>

#include "usard/core/time.hpp"
#include "usard/hal/sim/renderer.hpp"
#include "usard/hal/sim/sim_world.hpp"

namespace usard::hal::sim {

/// What truth.json records about the cameras besides their mounts.
struct TruthCameras {
  CameraIntrinsics visual;
  CameraIntrinsics thermal;
};

/// The ground truth of a simulated run, in the map frame (the robot's
/// start pose, where the daemon's map starts) and the scenario's world
/// frame: every victim, mannequin, poster, heat source and hazmat sign; the
/// robot's true trajectory at `trajectory_rate_hz` up to `until`; and the
/// sensor extrinsics and camera intrinsics.
nlohmann::json truthDocument(const SimWorld& world, const TruthCameras& cameras, Duration until,
                             double trajectory_rate_hz = 100.0);

}  // namespace usard::hal::sim
