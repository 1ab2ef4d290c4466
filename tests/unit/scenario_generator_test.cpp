// usar-sim generate's buildings: the validator accepts every one of 200
// seeds, the same seed gives the same file, and over the seeds the worlds
// hold what the SLAM and detector evaluations need: every posture, build,
// clothing texture, wall material and hazmat class, cold and hidden
// victims, heat sources of every kind, decoys, dark and bright areas.

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <set>
#include <string>

#include "usard/hal/sim/scenario.hpp"
#include "usard/hal/sim/scenario_generator.hpp"
#include "usard/hal/sim/sim_world.hpp"

namespace usard::hal::sim {
namespace {

std::string describe(const std::vector<schema::Issue>& issues) {
  std::string s;
  for (const auto& i : issues) s += i.format() + "\n";
  return s;
}

TEST(ScenarioGenerator, TheValidatorAcceptsEveryOneOf200Seeds) {
  std::set<Posture> postures;
  std::set<Build> builds;
  std::set<ClothingTexture> textures;
  std::set<Material> wall_materials;
  std::set<HazmatClass> classes;
  std::set<HeatSourceKind> heat_kinds;
  std::size_t cold = 0, hidden = 0, mannequins = 0, posters = 0, dark = 0, bright = 0, loops = 0;
  double min_width = 1e9, max_width = 0.0;
  for (std::uint64_t seed = 1; seed <= 200; ++seed) {
    const GeneratedScenario g = generateScenario(seed);
    const ScenarioResult sc = loadScenarioText(g.yaml, "generated");
    ASSERT_TRUE(sc.has_value()) << "seed " << seed << ":\n" << describe(sc.error());
    EXPECT_EQ(sc->name, "generated-" + std::to_string(seed));
    EXPECT_GE(sc->victims.size(), 1U) << seed;
    EXPECT_EQ(static_cast<int>(sc->victims.size()), g.summary.victims);
    EXPECT_EQ(static_cast<int>(sc->hazmat_signs.size()), g.summary.hazmat_signs);
    EXPECT_GE(g.summary.path_length_m, 2.0 * g.summary.width_m - 4.0) << "every corridor both ways";
    for (const Figure& v : sc->victims) {
      postures.insert(v.posture);
      builds.insert(v.build);
      textures.insert(v.texture);
      if (v.skin_c < 31.0) ++cold;
      EXPECT_GT(v.skin_c, v.clothing_c);
      EXPECT_TRUE(v.position.x() > 0.0 && v.position.x() < g.summary.width_m) << seed;
    }
    hidden += static_cast<std::size_t>(g.summary.hidden_victims);
    mannequins += sc->mannequins.size();
    posters += sc->posters.size();
    for (const Wall& w : sc->walls) wall_materials.insert(w.material);
    for (const HazmatSign& h : sc->hazmat_signs) classes.insert(h.hazmat);
    for (const HeatSource& h : sc->heat_sources) heat_kinds.insert(h.kind);
    for (const LightingArea& a : sc->lighting) {
      if (a.level < 0.3) ++dark;
      if (a.level > 1.05) ++bright;
    }
    if (g.summary.corridors >= 3) ++loops;
    min_width = std::min(min_width, g.summary.width_m);
    max_width = std::max(max_width, g.summary.width_m);
  }
  EXPECT_EQ(postures.size(), 3U);
  EXPECT_EQ(builds.size(), 3U);
  EXPECT_EQ(textures.size(), 3U);
  EXPECT_EQ(wall_materials.size(), 8U) << "every wall material, glass among them";
  EXPECT_EQ(classes.size(), hazmatClassNames().size()) << "all 16 hazmat classes";
  EXPECT_EQ(heat_kinds.size(), 6U) << "every kind of heat source";
  EXPECT_GT(cold, 20U);
  EXPECT_GT(hidden, 50U);
  EXPECT_GT(mannequins, 50U);
  EXPECT_GT(posters, 50U);
  EXPECT_GT(dark, 100U);
  EXPECT_GT(bright, 50U);
  EXPECT_GT(loops, 30U) << "buildings whose corridors form loops";
  EXPECT_LT(min_width, 30.0);
  EXPECT_GT(max_width, 50.0);
}

TEST(ScenarioGenerator, TheSameSeedGivesTheSameFileAndAnotherSeedAnotherBuilding) {
  const std::string a = generateScenario(17).yaml;
  EXPECT_EQ(a, generateScenario(17).yaml);
  EXPECT_NE(a, generateScenario(18).yaml);
}

TEST(ScenarioGenerator, TheRobotDrivesTheWholePathWithoutLeavingTheCorridorsAndRooms) {
  for (std::uint64_t seed : {3U, 77U, 150U}) {
    const GeneratedScenario g = generateScenario(seed);
    const auto sc = loadScenarioText(g.yaml, "generated");
    ASSERT_TRUE(sc.has_value());
    const auto world = SimWorld::fromScenario(*sc, std::chrono::hours(2));
    ASSERT_TRUE(world.has_value()) << world.error().message;
    const auto& motion = world->motion();
    ASSERT_FALSE(motion.empty());
    // It reaches the path's end (back at its start).
    const auto& end = sc->robot.waypoints.back();
    EXPECT_LT(std::hypot(motion.back().pose.x - end.x(), motion.back().pose.y - end.y()), 0.3) << seed;
    // It never comes within 15 cm of a wall (the follower cuts corners).
    for (std::size_t i = 0; i < motion.size(); i += 10) {
      const Eigen::Vector2d p{motion[i].pose.x, motion[i].pose.y};
      for (const Wall& w : sc->walls) {
        const Eigen::Vector2d d = w.to - w.from;
        const double t = std::clamp((p - w.from).dot(d) / d.squaredNorm(), 0.0, 1.0);
        const double along = t * d.norm();
        bool in_opening = false;
        for (const Opening& o : w.openings) in_opening = in_opening || (along > o.at_m && along < o.at_m + o.width_m);
        if (in_opening) continue;
        ASSERT_GT((w.from + t * d - p).norm(), 0.15) << "seed " << seed << " at " << p.transpose();
      }
    }
  }
}

}  // namespace
}  // namespace usard::hal::sim
