// The simulator's scene, renderer and sensor models: geometry against
// analytic answers, the three sensors agreeing on where a person is,
// determinism, and the scenarios that ship.

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <map>
#include <numbers>
#include <random>
#include <set>
#include <string>
#include <tuple>
#include <vector>

#include "usard/hal/sim/camera_models.hpp"
#include "usard/hal/sim/laser_caster.hpp"
#include "usard/hal/sim/scenario.hpp"
#include "usard/hal/sim/sign_images.hpp"
#include "usard/hal/sim/sim_world.hpp"
#include "usard/hal/sim/truth.hpp"
#include "usard/testing/files.hpp"

namespace usard::hal::sim {
namespace {

// A 10 m x 6 m room, a glass east wall with a plaster wall 2 m behind it,
// and one person standing 4 m ahead of the robot, facing it.
const std::string kBaseRoom = R"(
version: 1
name: test-room
seed: 3
world:
  walls:
    - {from: [0, 0], to: [10, 0]}
    - {from: [10, 0], to: [10, 6], material: glass}
    - {from: [12, -1], to: [12, 7]}
    - {from: [10, 6], to: [0, 6]}
    - {from: [0, 6], to: [0, 0]}
robot:
  path: {closed: false, waypoints: [[1, 3], [2, 3]]}
)";
const std::string kTestRoom =
    kBaseRoom + "victims:\n  - {position: [5.0, 3.0], heading_deg: 180, posture: standing, height_m: 1.75}\n";

std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const auto pos = text.find(from);
  EXPECT_NE(pos, std::string::npos) << from;
  if (pos != std::string::npos) text.replace(pos, from.size(), to);
  return text;
}

Scenario testRoomScenario(const std::string& extra = "") {
  auto sc = loadScenarioText(kTestRoom + extra, "test-room.yaml");
  EXPECT_TRUE(sc.has_value());
  return sc ? *sc : Scenario{};
}

SimWorld testRoom(const std::string& extra = "") {
  return *SimWorld::fromScenario(testRoomScenario(extra), std::chrono::seconds(10));
}

SimWorld officeLoop() {
  auto sc = loadScenarioFile(usard::testing::sourcePath("config/scenarios/office-loop.yaml").string());
  EXPECT_TRUE(sc.has_value());
  return *SimWorld::fromScenario(*sc, std::chrono::minutes(10));
}

TEST(SceneLaser, WallsGlassAndBodiesAtAnalyticDistances) {
  const SimWorld w = testRoom();
  const Scene& scene = w.scene();
  // South wall, 3 m below; west wall 1 m behind.
  EXPECT_NEAR(scene.castLaserRay({1, 3}, 0.18, -std::numbers::pi / 2, 30).range, 3.0, 1e-9);
  EXPECT_NEAR(scene.castLaserRay({1, 3}, 0.18, std::numbers::pi, 30).range, 1.0, 1e-9);
  // Through the glass to the wall behind it, or nothing when that is out of range.
  EXPECT_NEAR(scene.castLaserRay({1, 1}, 0.18, 0.0, 30).range, 11.0, 1e-9);
  EXPECT_TRUE(std::isinf(scene.castLaserRay({1, 1}, 0.18, 0.0, 10.5).range));
  // Straight ahead, at 0.18 m, the beam passes between the legs; just left
  // of the middle it hits the left shin, a little nearer than the person's centre.
  const LaserHit between = scene.castLaserRay({1, 3}, 0.18, 0.0, 30);
  EXPECT_NEAR(between.range, 11.0, 1e-9) << "between the legs, through the glass";
  double nearest = 1e9;
  std::uint16_t object = 0;
  for (double a = -0.05; a <= 0.05; a += 0.001) {
    const LaserHit h = scene.castLaserRay({1, 3}, 0.18, a, 30);
    if (h.range < nearest) {
      nearest = h.range;
      object = h.object;
    }
  }
  EXPECT_EQ(scene.objects()[object].kind, ObjectKind::kVictim);
  EXPECT_GT(nearest, 4.0 - 0.12);  // the shins are within 12 cm of the body's centre line
  EXPECT_LT(nearest, 4.0 + 0.05);
  // Above the legs' height nothing but the far wall.
  EXPECT_NEAR(scene.castLaserRay({1, 3}, 2.2, 0.01, 30).range, 11.0 / std::cos(0.01), 1e-9);
}

TEST(SceneLaser, ALyingPersonShowsAsATorsoAtLaserHeight) {
  const SimWorld w = testRoom();
  Scenario sc = testRoomScenario();
  sc.victims[0].posture = Posture::kLying;
  sc.victims[0].heading_rad = std::numbers::pi / 2;  // head to the north, across the beam
  const SimWorld lying = *SimWorld::fromScenario(sc, std::chrono::seconds(1));
  const LaserHit h = lying.scene().castLaserRay({1, 3}, 0.18, 0.0, 30);
  EXPECT_EQ(lying.scene().objects()[h.object].kind, ObjectKind::kVictim);
  EXPECT_NEAR(h.range, 4.0 - 0.2, 0.1) << "the near arm or hip, lying beside the body's centre line";
  EXPECT_TRUE(std::isinf(lying.scene().castLaserRay({1, 3}, 0.5, 0.0, 10.5).range)) << "a lying person is low";
}

TEST(SceneLaser, BinnedCasterGivesTheBruteForceHits) {
  const SimWorld w = officeLoop();
  const Scene& scene = w.scene();
  LaserCaster caster(scene, 0.18);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> x(4.2, 39.8), y(0.2, 29.8), angle(-4.0, 4.0);
  int hits = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const Eigen::Vector2d origin(x(rng), y(rng));
    caster.prepare(origin, 30.0);
    for (int k = 0; k < 400; ++k) {
      const double a = angle(rng);
      const LaserHit fast = caster.cast(a);
      const LaserHit slow = scene.castLaserRay(origin, 0.18, a, 30.0);
      ASSERT_EQ(std::isinf(fast.range), std::isinf(slow.range)) << origin.transpose() << " angle " << a;
      if (std::isfinite(slow.range)) {
        ASSERT_NEAR(fast.range, slow.range, 1e-9) << origin.transpose() << " angle " << a;
        ++hits;
      }
    }
  }
  EXPECT_GT(hits, 40 * 400 * 9 / 10);
}

/// Pixels of one truth object in a rasterized frame.
struct Blob {
  double column{0}, top{1e9}, bottom{-1e9};
  long count{0};
};
Blob blobOf(const SceneRenderer& r, const Scene& scene, std::uint16_t object) {
  std::vector<std::uint16_t> ids;
  r.objectBuffer(scene, ids);
  const auto& k = r.renderIntrinsics();
  Blob b;
  for (int y = 0; y < k.height; ++y) {
    for (int x = 0; x < k.width; ++x) {
      if (ids[static_cast<std::size_t>(y * k.width + x)] != object) continue;
      b.column += x + 0.5;
      b.top = std::min<double>(b.top, y);
      b.bottom = std::max<double>(b.bottom, y + 1);
      ++b.count;
    }
  }
  if (b.count > 0) b.column /= static_cast<double>(b.count);
  return b;
}

std::uint16_t victimObject(const Scene& scene) {
  for (std::size_t i = 0; i < scene.objects().size(); ++i) {
    if (scene.objects()[i].kind == ObjectKind::kVictim) return static_cast<std::uint16_t>(i);
  }
  return 0;
}

TEST(SceneProjection, VisualThermalAndLaserAgreeOnThePersonsBearing) {
  // The person stands off to the left so the bearing is not trivially zero,
  // and the cameras look level so the box height is easy to predict.
  Scenario sc = testRoomScenario();
  sc.victims[0].position = {5.0, 4.0};
  RobotDescription robot = RobotDescription::builtIn();
  robot.visual_camera.mount.pitch_rad = 0;
  robot.thermal_camera.mount.pitch_rad = 0;
  const SimWorld w = *SimWorld::fromScenario(sc, std::chrono::seconds(1), robot);
  const SimSensors& mounts = w.sensors();
  const Scene& scene = w.scene();
  const std::uint16_t person = victimObject(scene);
  const TimePoint t{};

  auto bearingFrom = [&](const SensorMount& mount, const Eigen::Vector3d& target) {
    const Eigen::Vector3d p = w.sensorPose(t, mount).inverse() * target;
    return std::atan2(p.y(), p.x());
  };
  const Eigen::Vector3d centre(5.0, 4.0, 1.0);

  // Visual: the box's centre column through the pinhole model.
  const auto vk = CameraIntrinsics::fromHorizontalFov(640, 480, mounts.visual_camera.hfov_rad);
  SceneRenderer visual(vk);
  visual.rasterize(scene, cameraPoseAt(w, t, mounts.visual_camera));
  const Blob vb = blobOf(visual, scene, person);
  ASSERT_GT(vb.count, 1000);
  const double visual_bearing = -std::atan((vb.column - vk.cx) / vk.fx);
  EXPECT_NEAR(visual_bearing, bearingFrom(mounts.visual_camera, centre), 0.02);

  // Its box height matches the distance: H * f / d for a level camera.
  const double distance = (w.sensorPose(t, mounts.visual_camera).inverse() * centre).x();  // depth
  EXPECT_NEAR(vb.bottom - vb.top, 1.75 * vk.fy / distance, 0.08 * 1.75 * vk.fy / distance);

  // Thermal: the warm pixels' centroid, from the rendered centi-kelvin image.
  const auto tk = CameraIntrinsics::fromHorizontalFov(160, 120, mounts.thermal_camera.hfov_rad);
  SceneRenderer thermal(tk, kThermalSupersample);
  std::vector<std::uint16_t> ck(160 * 120);
  renderThermalFrame(w, thermal, t, 1, 0.05, {}, ck.data(), 160);
  double sum = 0;
  int warm = 0;
  for (int y = 0; y < 120; ++y) {
    for (int x = 0; x < 160; ++x) {
      if (ck[static_cast<std::size_t>(y * 160 + x)] > static_cast<std::uint16_t>((27.0 + 273.15) * 100)) {
        sum += x + 0.5;
        ++warm;
      }
    }
  }
  ASSERT_GT(warm, 30);
  const double thermal_bearing = -std::atan((sum / warm - tk.cx) / tk.fx);
  EXPECT_NEAR(thermal_bearing, bearingFrom(mounts.thermal_camera, centre), 0.03);

  // Laser: the beams that hit the person.
  LaserCaster caster(scene, mounts.laser.position.z());
  const Eigen::Isometry3d laser = w.sensorPose(t, mounts.laser);
  caster.prepare(laser.translation().head<2>(), 30);
  double beam_sum = 0;
  int beams = 0;
  for (int i = 0; i < 1081; ++i) {
    const double a = -0.75 * std::numbers::pi + i * 1.5 * std::numbers::pi / 1080;
    if (caster.cast(a).object == person) {
      beam_sum += a;
      ++beams;
    }
  }
  ASSERT_GT(beams, 3);
  EXPECT_NEAR(beam_sum / beams, bearingFrom(mounts.laser, centre), 0.03);
}

TEST(SceneProjection, AHiddenPersonIsHiddenInBothCameras) {
  // A cabinet between the robot and the person's legs and torso.
  const std::string cabinet =
      "  furniture:\n    - {kind: cabinet, min: [3.6, 2.4], max: [4.0, 3.6], height_m: 1.0, material: metal}\n";
  auto sc = loadScenarioText(replaced(kTestRoom, "robot:", cabinet + "robot:"), "hidden.yaml");
  ASSERT_TRUE(sc.has_value());
  const SimWorld w = *SimWorld::fromScenario(*sc, std::chrono::seconds(1));
  const std::uint16_t person = victimObject(w.scene());
  const auto vk = CameraIntrinsics::fromHorizontalFov(640, 480, w.sensors().visual_camera.hfov_rad);
  const auto tk = CameraIntrinsics::fromHorizontalFov(160, 120, w.sensors().thermal_camera.hfov_rad);
  for (const auto& [mount, k, ss] : {std::tuple{w.sensors().visual_camera, vk, 1},
                                     std::tuple{w.sensors().thermal_camera, tk, kThermalSupersample}}) {
    SceneRenderer main(k, ss), alone(k, ss);
    const CameraPose pose = cameraPoseAt(w, TimePoint{}, mount);
    main.rasterize(w.scene(), pose);
    alone.rasterize(w.scene(), pose, person);
    const Blob seen = blobOf(main, w.scene(), person);
    long all = 0;
    for (auto p : alone.primitives()) all += p != SceneRenderer::kNoPrimitive ? 1 : 0;
    ASSERT_GT(all, 0);
    const double visible = static_cast<double>(seen.count) / static_cast<double>(all);
    EXPECT_GT(visible, 0.05) << "the head shows above the cabinet";
    EXPECT_LT(visible, 0.5) << "most of the body is hidden";
  }
}

TEST(SceneRender, SameSeedSameFramesOtherSeedOtherNoise) {
  const SimWorld w = officeLoop();
  const auto vk = CameraIntrinsics::fromHorizontalFov(640, 480, w.sensors().visual_camera.hfov_rad);
  SceneRenderer r(vk);
  std::vector<std::uint8_t> a(640 * 480 * 3), b(a.size()), c(a.size());
  const TimePoint t = TimePoint{} + std::chrono::seconds(30);
  renderVisualFrame(w, r, t, 11, a.data(), 640 * 3);
  renderVisualFrame(w, r, t, 11, b.data(), 640 * 3);
  renderVisualFrame(w, r, t, 12, c.data(), 640 * 3);
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);
  // Noise, not a different picture: the frames differ by a few grey levels.
  double diff = 0;
  for (std::size_t i = 0; i < a.size(); ++i) diff += std::abs(int(a[i]) - int(c[i]));
  EXPECT_LT(diff / static_cast<double>(a.size()), 6.0);
  EXPECT_GT(diff / static_cast<double>(a.size()), 0.3);
}

TEST(SceneRender, ThermalFreezesDuringFlatFieldCorrection) {
  const SimWorld w = officeLoop();
  const auto tk = CameraIntrinsics::fromHorizontalFov(160, 120, w.sensors().thermal_camera.hfov_rad);
  SceneRenderer r(tk, kThermalSupersample);
  std::vector<std::uint16_t> at_ffc(160 * 120), during(at_ffc.size()), after(at_ffc.size());
  const auto period = std::chrono::milliseconds(115);
  const TimePoint ffc = TimePoint{} + kFfcInterval;
  renderThermalFrame(w, r, ffc, 4, 0.05, {}, at_ffc.data(), 160);
  renderThermalFrame(w, r, ffc + kFfcFreeze / 2, 4, 0.05, {}, during.data(), 160);
  renderThermalFrame(w, r, ffc + kFfcFreeze + period, 4, 0.05, {}, after.data(), 160);
  EXPECT_EQ(at_ffc, during) << "the shutter is closed: the last frame repeats";
  EXPECT_NE(at_ffc, after);
}

TEST(SceneRender, DarkAreasGetLongerExposureAndTurnsBlur) {
  const SimWorld w = officeLoop();
  const auto vk = CameraIntrinsics::fromHorizontalFov(640, 480, w.sensors().visual_camera.hfov_rad);
  SceneRenderer r(vk);
  std::vector<std::uint8_t> px(640 * 480 * 3);
  // Find a moment in the bright east corridor, one in the dark west corridor, one in a turn.
  VisualFrame bright, dark, turning;
  for (double s = 0; s < 220; s += 0.5) {
    const TimePoint t = TimePoint{} + durationFromSeconds(s);
    const RobotMotion m = w.robotAt(t);
    if (m.pose.x > 38 && m.pose.y > 10 && m.pose.y < 20) bright = renderVisualFrame(w, r, t, 1, px.data(), 640 * 3);
    if (m.pose.x < 6 && m.pose.y > 13 && m.pose.y < 22) dark = renderVisualFrame(w, r, t, 1, px.data(), 640 * 3);
    if (std::fabs(m.yaw_rate_rad_s) > 0.5) turning = renderVisualFrame(w, r, t, 1, px.data(), 640 * 3);
  }
  EXPECT_GT(dark.exposure_s, 3 * bright.exposure_s);
  EXPECT_GT(turning.blur_px, 1.0F);
}

TEST(SignImages, PlacardsHaveTheirClassColoursAndDiffer) {
  auto at = [](const SceneImage& img, double u, double v) {
    return img.pixels[static_cast<std::size_t>(static_cast<int>(v * img.height) * img.width +
                                               static_cast<int>(u * img.width))];
  };
  auto redish = [](LinearRgb c) { return c.r > 0.5F && c.g < 0.15F && c.b < 0.15F; };
  const auto flammable = drawHazmatPlacard(HazmatClass::kFlammableLiquid, 128);
  EXPECT_TRUE(redish(at(flammable, 0.25, 0.5)));
  const auto gas = drawHazmatPlacard(HazmatClass::kNonFlammableGas, 128);
  EXPECT_GT(at(gas, 0.25, 0.5).g, 2 * at(gas, 0.25, 0.5).r);
  const auto corrosive = drawHazmatPlacard(HazmatClass::kCorrosive, 128);
  EXPECT_GT(at(corrosive, 0.5, 0.12).r, 0.8F) << "white top";
  EXPECT_LT(at(corrosive, 0.3, 0.7).r, 0.1F) << "black bottom";
  const auto radioactive = drawHazmatPlacard(HazmatClass::kRadioactive, 128);
  EXPECT_GT(at(radioactive, 0.3, 0.4).r, 0.8F);
  EXPECT_LT(at(radioactive, 0.3, 0.4).b, 0.1F) << "yellow top";
  std::vector<SceneImage> all;
  for (std::size_t c = 0; c < hazmatClassNames().size(); ++c)
    all.push_back(drawHazmatPlacard(static_cast<HazmatClass>(c), 64));
  for (std::size_t i = 0; i < all.size(); ++i) {
    for (std::size_t j = i + 1; j < all.size(); ++j) {
      double diff = 0;
      for (std::size_t p = 0; p < all[i].pixels.size(); ++p) {
        diff += std::fabs(all[i].pixels[p].r - all[j].pixels[p].r) +
                std::fabs(all[i].pixels[p].g - all[j].pixels[p].g) + std::fabs(all[i].pixels[p].b - all[j].pixels[p].b);
      }
      EXPECT_GT(diff / static_cast<double>(all[i].pixels.size()), 0.01)
          << hazmatClassNames()[i] << " vs " << hazmatClassNames()[j];
    }
  }
}

TEST(OfficeLoop, HasWhatTheIssueAsksAndTheRobotClosesTheLoop) {
  auto sc = loadScenarioFile(usard::testing::sourcePath("config/scenarios/office-loop.yaml").string());
  ASSERT_TRUE(sc.has_value());
  EXPECT_EQ(sc->victims.size(), 10U);
  int postures[3] = {0, 0, 0};
  for (const auto& v : sc->victims) ++postures[static_cast<int>(v.posture)];
  EXPECT_GE(postures[0], 2);
  EXPECT_GE(postures[1], 2);
  EXPECT_GE(postures[2], 2);
  EXPECT_GE(sc->heat_sources.size(), 6U);
  std::set<HazmatClass> classes;
  for (const auto& h : sc->hazmat_signs) classes.insert(h.hazmat);
  EXPECT_EQ(classes.size(), 9U);
  EXPECT_GE(sc->posters.size() + sc->mannequins.size(), 2U);

  const SimWorld w = *SimWorld::fromScenario(*sc, std::chrono::minutes(10));
  double length = 0;
  for (std::size_t i = 1; i < w.motion().size(); ++i) {
    length +=
        std::hypot(w.motion()[i].pose.x - w.motion()[i - 1].pose.x, w.motion()[i].pose.y - w.motion()[i - 1].pose.y);
  }
  EXPECT_NEAR(length, 120.0, 10.0);
  const double end_s = toSeconds(w.motion().back().time);
  EXPECT_LT(end_s, 225.0) << "config/sim.yaml's mission covers the loop";
  const Pose2D end = w.motion().back().pose;
  EXPECT_LT(std::hypot(end.x - sc->robot.start.x, end.y - sc->robot.start.y), 0.3) << "back where it started";
}

TEST(OfficeLoop, AtLeastThreeVictimsArePartlyHiddenAlongTheLoop) {
  const SimWorld w = officeLoop();
  const auto vk = CameraIntrinsics::fromHorizontalFov(320, 240, w.sensors().visual_camera.hfov_rad);
  SceneRenderer main(vk), alone(vk);
  std::map<std::uint16_t, double> best;  // the best view of each victim: its visible fraction
  for (double s = 0; s < 215; s += 1.0) {
    const CameraPose pose = cameraPoseAt(w, TimePoint{} + durationFromSeconds(s), w.sensors().visual_camera);
    main.rasterize(w.scene(), pose);
    for (std::uint16_t o = 1; o < w.scene().objects().size(); ++o) {
      if (w.scene().objects()[o].kind != ObjectKind::kVictim) continue;
      alone.rasterize(w.scene(), pose, o);
      long all = 0;
      for (auto p : alone.primitives()) all += p != SceneRenderer::kNoPrimitive ? 1 : 0;
      if (all < 200) continue;  // too small or out of view
      const double seen = static_cast<double>(blobOf(main, w.scene(), o).count) / static_cast<double>(all);
      best[o] = std::max(best[o], seen);
    }
  }
  EXPECT_EQ(best.size(), 10U) << "every victim is in view at some point";
  int partly = 0;
  for (const auto& [o, seen] : best) partly += seen < 0.9 ? 1 : 0;
  EXPECT_GE(partly, 3) << "never seen whole";
}

TEST(Truth, ListsEveryObjectInTheMapFrame) {
  const SimWorld w = officeLoop();
  const TruthCameras cams{CameraIntrinsics::fromHorizontalFov(640, 480, 1.1),
                          CameraIntrinsics::fromHorizontalFov(160, 120, 1.0)};
  const auto doc = truthDocument(w, cams, std::chrono::seconds(10));
  EXPECT_EQ(doc.at("victims").size(), 10U);
  EXPECT_EQ(doc.at("hazmat_signs").size(), 9U);
  EXPECT_GE(doc.at("heat_sources").size(), 6U);
  const auto& rows = doc.at("trajectory").at("rows");
  EXPECT_EQ(rows.size(), 1001U);  // 100 Hz for 10 s, both ends
  EXPECT_DOUBLE_EQ(rows[0][1].get<double>(), 0.0);
  // The robot starts at (5.2, 5.2) facing +x: world (20, 13.6) is (14.8, 8.4) in the map.
  const auto& v1 = doc.at("victims")[0];
  EXPECT_NEAR(v1.at("position_map")[0].get<double>(), 14.8, 1e-6);
  EXPECT_NEAR(v1.at("position_map")[1].get<double>(), 8.4, 1e-6);
  EXPECT_TRUE(doc.at("extrinsics").contains("thermal_camera"));
}

TEST(ScenarioObjects, EachClassOfErrorIsReported) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"victims:\n  - {position: [1, 1], posture: crouching}\n", "victims[0].posture"},
      {"victims:\n  - {position: [1, 1], clothing: {upper: [300, 0, 0]}}\n", "victims[0].clothing.upper"},
      {"victims:\n  - {position: [1, 1], skin_c: 80}\n", "victims[0].skin_c"},
      {"heat_sources:\n  - {kind: radiator, position: [1, 1], size_m: [1, 0.1, 0.5]}\n", "heat_sources[0].surface_c"},
      {"heat_sources:\n  - {kind: toaster, position: [1, 1], size_m: [1, 0.1, 0.5], surface_c: 50}\n",
       "heat_sources[0].kind"},
      {"hazmat_signs:\n  - {class: spicy, position: [0, 1], facing_deg: 0}\n", "hazmat_signs[0].class"},
      {"hazmat_signs:\n  - {class: oxygen, position: [0, 1]}\n", "hazmat_signs[0].facing_deg"},
      {"visual_decoys:\n  posters:\n    - {position: [0, 1], facing_deg: 0, aspect: 9}\n",
       "visual_decoys.posters[0].aspect"},
      {"visual_decoys:\n  mannequins:\n    - {position: [1, 1], skin_c: 30}\n", "visual_decoys.mannequins[0].skin_c"},
  };
  for (const auto& [extra, key] : cases) {
    auto r = loadScenarioText(kBaseRoom + extra, "t.yaml");
    ASSERT_FALSE(r.has_value()) << extra;
    bool named = false;
    for (const auto& i : r.error()) named = named || i.key == key;
    EXPECT_TRUE(named) << "expected an issue at " << key << " for:\n" << extra << "got: " << r.error()[0].format();
  }
  // A second "victims:" would silently replace the first.
  auto dup = loadScenarioText(kTestRoom + "victims:\n  - {position: [2, 2]}\n", "t.yaml");
  ASSERT_FALSE(dup.has_value());
  EXPECT_NE(dup.error()[0].message.find("duplicate key"), std::string::npos) << dup.error()[0].format();
  // Openings past the wall's end.
  const std::string text = replaced(kTestRoom, "- {from: [0, 0], to: [10, 0]}",
                                    "- {from: [0, 0], to: [10, 0], openings: [{at_m: 9.5, width_m: 1.0}]}");
  auto r = loadScenarioText(text, "t.yaml");
  ASSERT_FALSE(r.has_value());
  EXPECT_NE(r.error()[0].message.find("beyond the wall"), std::string::npos) << r.error()[0].format();
  // A path through a wall's door is fine; through the wall beside it is not.
  std::string doors = replaced(kTestRoom, "- {from: [0, 6], to: [0, 0]}",
                               "- {from: [0, 6], to: [0, 0], openings: [{at_m: 2.5, width_m: 1.0}]}");
  doors = replaced(doors, "[[1, 3], [2, 3]]", "[[1, 3], [-1, 3]]");
  EXPECT_TRUE(loadScenarioText(doors, "t.yaml").has_value());
  doors = replaced(doors, "[[1, 3], [-1, 3]]", "[[1, 4.5], [-1, 4.5]]");
  EXPECT_FALSE(loadScenarioText(doors, "t.yaml").has_value());
}

TEST(ScenarioObjects, NoiseLevelsPerDevice) {
  auto sc = loadScenarioText(
      kBaseRoom + "sensors:\n  laser: {noise: {range_m: 0.03}}\n  thermal_camera: {noise: {celsius: 0.2}}\n", "t.yaml");
  ASSERT_TRUE(sc.has_value());
  EXPECT_EQ(sc->noise.laser_range_m, 0.03);
  EXPECT_EQ(sc->noise.thermal_celsius, 0.2);
  EXPECT_FALSE(sc->noise.imu_gyro_rad_s.has_value()) << "unset: the device config's value stays";
  auto bad = loadScenarioText(kBaseRoom + "sensors:\n  laser: {noise: {celsius: 0.2}}\n", "t.yaml");
  ASSERT_FALSE(bad.has_value());
  EXPECT_EQ(bad.error()[0].key, "sensors.laser.noise.celsius");
}

TEST(ScenarioObjects, AMissingSignImageIsAnErrorNamingTheFile) {
  auto parsed = loadScenarioText(
      kBaseRoom + "hazmat_signs:\n  - {class: oxygen, position: [0, 2], facing_deg: 0, image: no-such-placard.png}\n",
      "t.yaml");
  ASSERT_TRUE(parsed.has_value());
  const auto w = SimWorld::fromScenario(*parsed, std::chrono::seconds(1));
  ASSERT_FALSE(w.has_value());
  EXPECT_NE(w.error().message.find("no-such-placard.png"), std::string::npos) << w.error().message;
}

}  // namespace
}  // namespace usard::hal::sim
