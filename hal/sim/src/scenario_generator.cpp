#include "usard/hal/sim/scenario_generator.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <optional>
#include <random>
#include <string_view>
#include <vector>

#include <fmt/format.h>

#include "usard/hal/sim/scenario.hpp"

namespace usard::hal::sim {
namespace {

/// Sampling from the raw bits of mt19937_64 (which the standard fixes):
/// the standard's distributions differ between libraries, and a generated
/// building must be the same everywhere.
class Sampler {
 public:
  explicit Sampler(std::uint64_t seed) : engine_(seed ^ 0x5eed'b01d'1a9eULL) {}
  double uniform(double lo, double hi) {
    const double unit = static_cast<double>(engine_() >> 11) * 0x1.0p-53;
    return lo + (hi - lo) * unit;
  }
  int integer(int lo, int hi) {  // inclusive
    return lo + static_cast<int>(engine_() % static_cast<std::uint64_t>(hi - lo + 1));
  }
  bool chance(double p) { return uniform(0.0, 1.0) < p; }
  /// An index drawn with the given weights.
  std::size_t weighted(std::initializer_list<double> weights) {
    double total = 0.0;
    for (double w : weights) total += w;
    double x = uniform(0.0, total);
    std::size_t i = 0;
    for (double w : weights) {
      if (x < w) return i;
      x -= w;
      ++i;
    }
    return weights.size() - 1;
  }

 private:
  std::mt19937_64 engine_;
};

double round2(double v) {
  return std::round(v * 100.0) / 100.0;
}

struct Point {
  double x{0.0};
  double y{0.0};
};

struct Rect {
  double x0, y0, x1, y1;
  [[nodiscard]] double width() const { return x1 - x0; }
  [[nodiscard]] double depth() const { return y1 - y0; }
  [[nodiscard]] Point centre() const { return {0.5 * (x0 + x1), 0.5 * (y0 + y1)}; }
  [[nodiscard]] Rect shrunk(double m) const { return {x0 + m, y0 + m, x1 - m, y1 - m}; }
};

struct OpeningSpec {
  double at_m;
  double width_m;
  double height_m;  ///< 0: the default door height
};

struct WallSpec {
  Point from;
  Point to;
  std::string_view material;
  std::vector<OpeningSpec> openings;
};

/// A room or a hall, entered from the corridor on one of its long sides.
struct Space {
  Rect rect;
  bool hall{false};
  double corridor_y{0.0};       ///< the corridor wall's y
  int inward{1};                ///< +1: the space lies above its corridor wall
  std::vector<double> entries;  ///< x of each door or opening centre on the corridor wall
  int corridor{0};              ///< index of the horizontal corridor
  bool visited{false};
};

struct Box {
  Rect rect;
  std::string_view kind;
  double height_m;
  std::string_view material;
};

struct Segment {
  Point a;
  Point b;
};

/// Distance from a segment to a rectangle (0 if they touch).
double segmentToRect(const Segment& s, const Rect& r) {
  // Sampled along the segment: exact enough at 2 cm for a clearance test.
  const double len = std::hypot(s.b.x - s.a.x, s.b.y - s.a.y);
  const int n = std::max(1, static_cast<int>(len / 0.02));
  double best = 1e9;
  for (int i = 0; i <= n; ++i) {
    const double t = static_cast<double>(i) / n;
    const double x = s.a.x + t * (s.b.x - s.a.x), y = s.a.y + t * (s.b.y - s.a.y);
    const double dx = std::max({r.x0 - x, 0.0, x - r.x1});
    const double dy = std::max({r.y0 - y, 0.0, y - r.y1});
    best = std::min(best, std::hypot(dx, dy));
  }
  return best;
}

bool overlaps(const Rect& a, const Rect& b, double margin) {
  return a.x0 < b.x1 + margin && b.x0 < a.x1 + margin && a.y0 < b.y1 + margin && b.y0 < a.y1 + margin;
}

constexpr std::array<std::string_view, 8> kWallMaterials{"plaster", "wood",    "tiles",  "metal",
                                                         "glass",   "plywood", "carpet", "concrete"};

class BuildingGenerator {
 public:
  explicit BuildingGenerator(std::uint64_t seed) : seed_(seed), rng_(seed) {}

  GeneratedScenario run() {
    layOutFloor();
    planPath();
    furnish();
    placeVictims();
    placeDecoysAndHeat();
    placeSigns();
    GeneratedScenario out;
    out.yaml = write();
    out.summary = summary_;
    return out;
  }

 private:
  std::string_view partitionMaterial() {
    // Every material a wall may have, plaster most often.
    return kWallMaterials[rng_.weighted({0.45, 0.1, 0.06, 0.06, 0.1, 0.1, 0.03, 0.1})];
  }

  void layOutFloor() {
    width_ = round2(rng_.uniform(24.0, 56.0));
    depth_ = round2(rng_.uniform(16.0, 40.0));
    corridor_width_ = round2(rng_.uniform(1.8, 2.6));
    wall_height_ = round2(rng_.uniform(2.5, 3.4));
    const double cw = corridor_width_;
    // Corridors along the length (y positions of their lower walls).
    if (depth_ >= 26.0 && rng_.chance(0.5)) {
      const double a = round2(rng_.uniform(4.0, 0.4 * depth_ - cw));
      const double b = round2(rng_.uniform(a + cw + 6.0, depth_ - 4.0 - cw));
      corridors_y_ = {a, b};
    } else {
      corridors_y_ = {round2(rng_.uniform(4.0, depth_ - 4.0 - cw))};
    }
    // Across: two corridors along the length need one to connect them.
    int across = 0;
    if (corridors_y_.size() == 2) {
      across = width_ > 36.0 && rng_.chance(0.5) ? 2 : 1;
    } else {
      across = rng_.integer(0, width_ > 30.0 ? 2 : 1);
    }
    if (across == 1) {
      corridors_x_ = {round2(rng_.uniform(0.3 * width_, 0.7 * width_ - cw))};
    } else if (across == 2) {
      const double a = round2(rng_.uniform(0.2 * width_, 0.4 * width_ - cw));
      const double b = round2(rng_.uniform(0.6 * width_, 0.8 * width_ - cw));
      corridors_x_ = {a, b};
    }
    summary_.width_m = width_;
    summary_.depth_m = depth_;
    summary_.corridors = static_cast<int>(corridors_y_.size() + corridors_x_.size());
    outerWalls();
    // The blocks between the corridors.
    std::vector<std::pair<double, double>> xs, ys;
    double x = 0.0;
    for (double c : corridors_x_) {
      xs.emplace_back(x, c);
      x = c + cw;
    }
    xs.emplace_back(x, width_);
    double y = 0.0;
    for (double c : corridors_y_) {
      ys.emplace_back(y, c);
      y = c + cw;
    }
    ys.emplace_back(y, depth_);
    for (const auto& [x0, x1] : xs) {
      for (std::size_t row = 0; row < ys.size(); ++row) {
        const auto [y0, y1] = ys[row];
        const bool below = row > 0;              // a corridor under the block
        const bool above = row + 1 < ys.size();  // and over it
        if (below && above && y1 - y0 >= 8.0) {
          // A deep middle band: two rows of rooms, back to back.
          const double mid = round2(0.5 * (y0 + y1) + rng_.uniform(-1.0, 1.0));
          walls_.push_back({{x0, mid}, {x1, mid}, partitionMaterial(), {}});
          rowOfSpaces({x0, y0, x1, mid}, y0, +1, static_cast<int>(row) - 1);
          rowOfSpaces({x0, mid, x1, y1}, y1, -1, static_cast<int>(row));
        } else if (below) {
          rowOfSpaces({x0, y0, x1, y1}, y0, +1, static_cast<int>(row) - 1);
        } else {
          rowOfSpaces({x0, y0, x1, y1}, y1, -1, static_cast<int>(row));
        }
      }
    }
  }

  void outerWalls() {
    outer_material_ = rng_.chance(0.6) ? "concrete" : "plaster";
    const std::array<Point, 5> corners{Point{0, 0}, {width_, 0}, {width_, depth_}, {0, depth_}, {0, 0}};
    for (int side = 0; side < 4; ++side) {
      const Point a = corners[static_cast<std::size_t>(side)], b = corners[static_cast<std::size_t>(side + 1)];
      const double length = std::hypot(b.x - a.x, b.y - a.y);
      const auto at = [&](double s) { return Point{a.x + (b.x - a.x) * s / length, a.y + (b.y - a.y) * s / length}; };
      double s = 0.0;
      while (s < length) {
        const double solid = round2(rng_.uniform(2.0, 7.0));
        const double window = round2(rng_.uniform(1.0, 2.5));
        if (s + solid + window + 1.0 > length || !rng_.chance(0.55)) {
          const double end = std::min(length, s + solid);
          const double stop = length - end < 1.0 ? length : end;
          walls_.push_back({at(s), at(stop), outer_material_, {}});
          s = stop;
          continue;
        }
        walls_.push_back({at(s), at(s + solid), outer_material_, {}});
        walls_.push_back({at(s + solid), at(s + solid + window), "glass", {}});
        windows_.push_back({at(s + solid), at(s + solid + window)});
        s += solid + window;
      }
    }
  }

  /// Rooms or a hall in `row`, entered from the corridor wall at y = wall_y.
  void rowOfSpaces(const Rect& row, double wall_y, int inward, int corridor) {
    WallSpec corridor_wall{{row.x0, wall_y}, {row.x1, wall_y}, rng_.chance(0.8) ? "plaster" : partitionMaterial(), {}};
    std::vector<Rect> rooms;
    const bool hall = row.width() >= 6.0 && rng_.chance(0.3);
    if (hall) {
      rooms.push_back(row);
    } else {
      double x = row.x0;
      while (x < row.x1 - 1e-6) {
        const double w = round2(rng_.uniform(3.0, 7.0));
        const double end = row.x1 - (x + w) < 2.8 ? row.x1 : x + w;
        rooms.push_back({x, row.y0, end, row.y1});
        x = end;
      }
    }
    for (std::size_t i = 0; i < rooms.size(); ++i) {
      Space space;
      space.rect = rooms[i];
      space.hall = hall;
      space.corridor_y = wall_y;
      space.inward = inward;
      space.corridor = corridor;
      const Rect& r = rooms[i];
      if (hall) {
        // One to three wide openings, some without a lintel.
        const int n = std::clamp(static_cast<int>(r.width() / 4.0), 1, 3);
        const int count = rng_.integer(1, n);
        const double slot = r.width() / count;  // at least 4 m
        for (int k = 0; k < count; ++k) {
          const double w = std::floor(100.0 * rng_.uniform(1.4, std::min(3.0, slot - 1.0))) / 100.0;
          const double at = std::ceil(100.0 * (r.x0 - row.x0 + k * slot + rng_.uniform(0.4, slot - w - 0.5))) / 100.0;
          corridor_wall.openings.push_back({at, w, rng_.chance(0.5) ? wall_height_ : 0.0});
          space.entries.push_back(row.x0 + at + 0.5 * w);
        }
        ++summary_.halls;
      } else {
        const double w = round2(rng_.uniform(1.0, 1.3));
        const double at = round2(r.x0 - row.x0 + rng_.uniform(0.35, r.width() - w - 0.35));
        corridor_wall.openings.push_back({at, w, 0.0});
        space.entries.push_back(row.x0 + at + 0.5 * w);
        ++summary_.rooms;
      }
      summary_.doors += static_cast<int>(space.entries.size());
      if (i > 0) {
        // The partition to the previous room, sometimes with a door.
        WallSpec partition{{r.x0, r.y0}, {r.x0, r.y1}, partitionMaterial(), {}};
        if (r.depth() > 2.5 && rng_.chance(0.3)) {
          const double w = round2(rng_.uniform(0.9, 1.1));
          partition.openings.push_back({round2(rng_.uniform(0.4, r.depth() - w - 0.4)), w, 0.0});
          ++summary_.doors;
        }
        walls_.push_back(partition);
      }
      spaces_.push_back(space);
    }
    walls_.push_back(corridor_wall);
    // The row's ends that face a corridor across the building.
    for (const double end_x : {row.x0, row.x1}) {
      if (end_x <= 0.0 || end_x >= width_) continue;
      WallSpec side{{end_x, row.y0}, {end_x, row.y1}, corridor_wall.material, {}};
      if (row.depth() > 2.6 && rng_.chance(0.4)) {
        const double w = round2(rng_.uniform(1.0, 1.2));
        side.openings.push_back({round2(rng_.uniform(0.4, row.depth() - w - 0.4)), w, 0.0});
        ++summary_.doors;
      }
      walls_.push_back(side);
    }
  }

  void addWaypoint(const Point& p) {
    if (!waypoints_.empty()) {
      const Point& q = waypoints_.back();
      const double d = std::hypot(p.x - q.x, p.y - q.y);
      if (d < 0.05) return;
      legs_.push_back({q, p});
      summary_.path_length_m += d;
    }
    waypoints_.push_back(p);
  }

  /// Into a space through its first entry, to its middle, and back out.
  void visit(Space& space, double corridor_centre_y) {
    space.visited = true;
    const double x = space.entries.front();
    const double inside_y = space.corridor_y + space.inward * std::min(1.0, 0.45 * space.rect.depth());
    addWaypoint({x, corridor_centre_y});
    addWaypoint({x, inside_y});
    const Point centre = space.rect.centre();
    if (std::hypot(centre.x - x, centre.y - inside_y) > 0.8) {
      addWaypoint(centre);
      addWaypoint({x, inside_y});
    }
    addWaypoint({x, corridor_centre_y});
  }

  struct Node {
    Point p;
    std::vector<std::size_t> edges;
  };
  struct Edge {
    std::size_t a, b;
    int horizontal;  ///< index of the corridor along the length, or -1
    bool used{false};
  };

  /// Every corridor both ways (each edge of the corridor grid out and
  /// back), entering about half of the rooms on the way.
  void planPath() {
    const double cw = corridor_width_;
    std::vector<Node> nodes;
    std::vector<Edge> edges;
    const auto node_at = [&](Point p) {
      for (std::size_t i = 0; i < nodes.size(); ++i) {
        if (std::hypot(nodes[i].p.x - p.x, nodes[i].p.y - p.y) < 1e-6) return i;
      }
      nodes.push_back({p, {}});
      return nodes.size() - 1;
    };
    const auto connect = [&](std::vector<std::size_t> along, bool by_x, int horizontal) {
      std::sort(along.begin(), along.end(), [&](std::size_t i, std::size_t j) {
        return by_x ? nodes[i].p.x < nodes[j].p.x : nodes[i].p.y < nodes[j].p.y;
      });
      for (std::size_t k = 0; k + 1 < along.size(); ++k) {
        edges.push_back({along[k], along[k + 1], horizontal});
        nodes[along[k]].edges.push_back(edges.size() - 1);
        nodes[along[k + 1]].edges.push_back(edges.size() - 1);
      }
    };
    const double end = 0.9;
    std::vector<std::vector<std::size_t>> on_h(corridors_y_.size()), on_v(corridors_x_.size());
    for (std::size_t i = 0; i < corridors_y_.size(); ++i) {
      const double y = corridors_y_[i] + 0.5 * cw;
      on_h[i].push_back(node_at({end, y}));
      on_h[i].push_back(node_at({width_ - end, y}));
      for (std::size_t j = 0; j < corridors_x_.size(); ++j) {
        const std::size_t n = node_at({corridors_x_[j] + 0.5 * cw, y});
        on_h[i].push_back(n);
        on_v[j].push_back(n);
      }
    }
    for (std::size_t j = 0; j < corridors_x_.size(); ++j) {
      const double x = corridors_x_[j] + 0.5 * cw;
      on_v[j].push_back(node_at({x, end}));
      on_v[j].push_back(node_at({x, depth_ - end}));
    }
    for (std::size_t i = 0; i < on_h.size(); ++i) connect(on_h[i], true, static_cast<int>(i));
    for (auto& v : on_v) connect(v, false, -1);
    // Depth-first from the west end of the first corridor: each edge out
    // and straight back if it leads somewhere seen, else on from there.
    std::vector<bool> seen(nodes.size(), false);
    const auto traverse = [&](const Edge& e, std::size_t from) {
      const Point a = nodes[from].p, b = nodes[e.a == from ? e.b : e.a].p;
      if (e.horizontal >= 0) {
        // Rooms whose door lies on this stretch, in the order passed.
        std::vector<Space*> on_the_way;
        for (Space& s : spaces_) {
          if (s.visited || s.corridor != e.horizontal) continue;
          const double x = s.entries.front();
          if (x > std::min(a.x, b.x) + 0.3 && x < std::max(a.x, b.x) - 0.3) on_the_way.push_back(&s);
        }
        const double direction = b.x > a.x ? 1.0 : -1.0;
        std::sort(on_the_way.begin(), on_the_way.end(), [&](const Space* s, const Space* t) {
          return direction * s->entries.front() < direction * t->entries.front();
        });
        for (Space* s : on_the_way) {
          if (rng_.chance(0.5)) visit(*s, a.y);
          s->visited = true;  // passed: not entered on the way back either
        }
      }
      addWaypoint(b);
    };
    const auto dfs = [&](const auto& self, std::size_t u) -> void {
      seen[u] = true;
      for (std::size_t k : nodes[u].edges) {
        Edge& e = edges[k];
        if (e.used) continue;
        e.used = true;
        const std::size_t v = e.a == u ? e.b : e.a;
        traverse(e, u);
        if (!seen[v]) self(self, v);
        traverse(e, v);
      }
    };
    addWaypoint(nodes[on_h[0].front()].p);
    dfs(dfs, on_h[0].front());
  }

  [[nodiscard]] bool clearOfPath(const Rect& r, double margin) const {
    return std::all_of(legs_.begin(), legs_.end(), [&](const Segment& s) { return segmentToRect(s, r) >= margin; });
  }
  [[nodiscard]] bool clearOfFurniture(const Rect& r, double margin) const {
    return std::none_of(furniture_.begin(), furniture_.end(),
                        [&](const Box& b) { return overlaps(b.rect, r, margin); });
  }
  [[nodiscard]] bool clearOfEntries(const Space& s, const Rect& r) const {
    for (double x : s.entries) {
      const Rect door{x - 0.9, std::min(s.corridor_y, s.corridor_y + s.inward * 1.4), x + 0.9,
                      std::max(s.corridor_y, s.corridor_y + s.inward * 1.4)};
      if (overlaps(door, r, 0.0)) return false;
    }
    return true;
  }

  void furnish() {
    struct Kind {
      std::string_view name;
      double w_lo, w_hi, d_lo, d_hi, h_lo, h_hi;
    };
    static constexpr std::array<Kind, 8> kKinds{{{"desk", 1.2, 1.8, 0.6, 0.8, 0.72, 0.78},
                                                 {"table", 0.8, 1.6, 0.8, 1.2, 0.7, 0.9},
                                                 {"cabinet", 0.8, 1.4, 0.4, 0.6, 1.2, 2.0},
                                                 {"shelf", 1.0, 2.5, 0.3, 0.5, 1.6, 2.2},
                                                 {"bed", 1.9, 2.1, 0.9, 1.4, 0.45, 0.6},
                                                 {"sofa", 1.6, 2.2, 0.8, 0.95, 0.75, 0.9},
                                                 {"crate", 0.4, 1.2, 0.4, 1.0, 0.3, 1.0},
                                                 {"rubble", 0.6, 2.0, 0.5, 1.5, 0.2, 0.6}}};
    static constexpr std::array<std::string_view, 4> kFurnitureMaterials{"wood", "metal", "plywood", "concrete"};
    for (Space& s : spaces_) {
      const int want = s.hall ? rng_.integer(2, 6) : rng_.integer(0, 3);
      for (int n = 0, tries = 0; n < want && tries < 40; ++tries) {
        const Kind& k = kKinds[rng_.weighted({3, 2, 2, 2, 1, 1, 1.5, 1})];
        double w = round2(rng_.uniform(k.w_lo, k.w_hi)), d = round2(rng_.uniform(k.d_lo, k.d_hi));
        if (rng_.chance(0.5)) std::swap(w, d);
        const Rect inner = s.rect.shrunk(0.08);
        if (inner.width() < w + 0.1 || inner.depth() < d + 0.1) continue;
        // Against a wall mostly, sometimes free-standing.
        double x = rng_.uniform(inner.x0, inner.x1 - w), y = rng_.uniform(inner.y0, inner.y1 - d);
        switch (rng_.integer(0, 4)) {
          case 0: x = inner.x0; break;
          case 1: x = inner.x1 - w; break;
          case 2: y = inner.y0; break;
          case 3: y = inner.y1 - d; break;
          default: break;
        }
        const Rect box{round2(x), round2(y), round2(x + w), round2(y + d)};
        if (box.x0 < inner.x0 - 1e-9 || box.y0 < inner.y0 - 1e-9 || box.x1 > inner.x1 + 1e-9 ||
            box.y1 > inner.y1 + 1e-9) {
          continue;
        }
        if (!clearOfPath(box, 0.45) || !clearOfFurniture(box, 0.3) || !clearOfEntries(s, box)) continue;
        const double h = round2(rng_.uniform(k.h_lo, k.h_hi));
        furniture_.push_back({box, k.name, h, kFurnitureMaterials[static_cast<std::size_t>(rng_.integer(0, 3))]});
        furniture_space_.push_back(static_cast<int>(&s - spaces_.data()));
        ++n;
      }
    }
    // Now and then a cabinet narrows a wide corridor.
    if (corridor_width_ >= 2.2 && rng_.chance(0.5)) {
      const double cy = corridors_y_.front();
      const double x = round2(rng_.uniform(2.0, width_ - 3.0));
      const Rect box{x, round2(cy + 0.05), round2(x + 1.0), round2(cy + 0.5)};
      if (clearOfPath(box, 0.45) && clearOfFurniture(box, 0.3)) {
        bool clear = true;
        for (const Space& s : spaces_) clear = clear && clearOfEntries(s, box);
        for (double vx : corridors_x_) clear = clear && (box.x1 < vx - 0.5 || box.x0 > vx + corridor_width_ + 0.5);
        if (clear) {
          furniture_.push_back({box, "cabinet", 1.9, "metal"});
          furniture_space_.push_back(-1);
        }
      }
    }
  }

  /// A free spot in `s` for a footprint of half-size `half`, clear of the
  /// path, the furniture, the entries and what was placed already.
  std::optional<Point> freeSpot(const Space& s, double half, double path_margin, int tries = 60) {
    const Rect inner = s.rect.shrunk(half + 0.15);
    if (inner.width() <= 0.0 || inner.depth() <= 0.0) return std::nullopt;
    for (int t = 0; t < tries; ++t) {
      const Point p{round2(rng_.uniform(inner.x0, inner.x1)), round2(rng_.uniform(inner.y0, inner.y1))};
      const Rect r{p.x - half, p.y - half, p.x + half, p.y + half};
      if (!clearOfPath(r, path_margin) || !clearOfFurniture(r, 0.1) || !clearOfEntries(s, r)) continue;
      if (std::any_of(occupied_.begin(), occupied_.end(), [&](const Rect& o) { return overlaps(o, r, 0.2); })) continue;
      occupied_.push_back(r);
      return p;
    }
    return std::nullopt;
  }

  /// Beside a piece of furniture in `s` (partly hidden behind it), or nothing.
  std::optional<Point> besideFurniture(int space, double half) {
    std::vector<std::size_t> here;
    for (std::size_t i = 0; i < furniture_.size(); ++i) {
      if (furniture_space_[i] == space) here.push_back(i);
    }
    if (here.empty()) return std::nullopt;
    const Box& b = furniture_[here[static_cast<std::size_t>(rng_.integer(0, static_cast<int>(here.size()) - 1))]];
    const Space& s = spaces_[static_cast<std::size_t>(space)];
    const Rect inner = s.rect.shrunk(half + 0.1);
    for (int side = rng_.integer(0, 3), t = 0; t < 4; ++t, side = (side + 1) % 4) {
      const Point c = b.rect.centre();
      Point p = c;
      if (side == 0) p.x = b.rect.x0 - half - 0.1;
      if (side == 1) p.x = b.rect.x1 + half + 0.1;
      if (side == 2) p.y = b.rect.y0 - half - 0.1;
      if (side == 3) p.y = b.rect.y1 + half + 0.1;
      p = {round2(p.x), round2(p.y)};
      const Rect r{p.x - half, p.y - half, p.x + half, p.y + half};
      if (r.x0 < inner.x0 - half || r.x1 > inner.x1 + half || r.y0 < inner.y0 - half || r.y1 > inner.y1 + half)
        continue;
      if (!clearOfPath(r, 0.5) || !clearOfEntries(s, r)) continue;
      if (std::any_of(occupied_.begin(), occupied_.end(), [&](const Rect& o) { return overlaps(o, r, 0.2); })) continue;
      bool inside_other = false;
      for (const Box& o : furniture_) inside_other = inside_other || overlaps(o.rect, r, 0.0);
      if (inside_other) continue;
      occupied_.push_back(r);
      return p;
    }
    return std::nullopt;
  }

  std::string colour() {
    return fmt::format("[{}, {}, {}]", rng_.integer(10, 245), rng_.integer(10, 245), rng_.integer(10, 245));
  }

  std::string figure(const Point& p, bool victim, bool hidden) {
    static constexpr std::array<std::string_view, 3> kPostures{"standing", "sitting", "lying"};
    static constexpr std::array<std::string_view, 3> kBuilds{"slim", "average", "heavy"};
    static constexpr std::array<std::string_view, 3> kTextures{"plain", "striped", "checked"};
    static constexpr std::array<std::string_view, 8> kSkins{"[245, 210, 180]", "[235, 190, 160]", "[224, 172, 140]",
                                                            "[200, 150, 120]", "[170, 120, 90]",  "[140, 100, 75]",
                                                            "[110, 75, 55]",   "[85, 60, 45]"};
    const std::string_view posture =
        victim ? kPostures[rng_.weighted({0.4, 0.3, 0.3})] : kPostures[rng_.weighted({0.7, 0.3, 0.0})];
    const double height = round2(rng_.chance(0.1) ? rng_.uniform(1.0, 1.4) : rng_.uniform(1.5, 1.95));
    std::string s = fmt::format(
        "  - {{position: [{:.2f}, {:.2f}], heading_deg: {}, posture: {}, height_m: {:.2f}, build: {},\n"
        "     clothing: {{upper: {}, lower: {}, texture: {}}}, skin: {}, hair: {}",
        p.x, p.y, rng_.integer(-180, 179), posture, height, kBuilds[static_cast<std::size_t>(rng_.integer(0, 2))],
        colour(), colour(), kTextures[rng_.weighted({0.6, 0.2, 0.2})],
        kSkins[static_cast<std::size_t>(rng_.integer(0, 7))], colour());
    if (victim) {
      // Cold victims (shock, a cold building) and thick clothing lower what
      // the thermal camera sees.
      const bool cold = rng_.chance(0.15);
      const double skin = cold ? rng_.uniform(27.0, 30.5) : rng_.uniform(31.0, 35.5);
      const double clothing = std::min(skin - 1.0, rng_.uniform(22.0, 32.0));
      s += fmt::format(",\n     skin_c: {:.1f}, clothing_c: {:.1f}", skin, clothing);
    }
    s += "}";
    if (hidden) s += "  # beside furniture, partly hidden";
    return s + "\n";
  }

  void placeVictims() {
    const int want = rng_.integer(2, 8);
    for (int n = 0, tries = 0; n < want && tries < 200; ++tries) {
      const int space = rng_.integer(0, static_cast<int>(spaces_.size()) - 1);
      // Lying victims need room for their length.
      const double half = 1.0;
      const bool hide = rng_.chance(0.35);
      std::optional<Point> p = hide ? besideFurniture(space, half) : std::nullopt;
      const bool hidden = p.has_value();
      if (!p) p = freeSpot(spaces_[static_cast<std::size_t>(space)], half, 0.6);
      if (!p) continue;
      victims_ += figure(*p, true, hidden);
      ++summary_.victims;
      if (hidden) ++summary_.hidden_victims;
      ++n;
    }
  }

  void placeDecoysAndHeat() {
    const int mannequins = rng_.integer(0, 2);
    for (int n = 0, tries = 0; n < mannequins && tries < 50; ++tries) {
      const auto& s = spaces_[static_cast<std::size_t>(rng_.integer(0, static_cast<int>(spaces_.size()) - 1))];
      if (const auto p = freeSpot(s, 0.6, 0.6)) {
        mannequins_ += figure(*p, false, false);
        ++summary_.mannequins;
        ++n;
      }
    }
    // Radiators under windows, inside the building.
    for (const Segment& w : windows_) {
      if (!rng_.chance(0.5)) continue;
      const Point mid{0.5 * (w.a.x + w.b.x), 0.5 * (w.a.y + w.b.y)};
      const double len = std::hypot(w.b.x - w.a.x, w.b.y - w.a.y);
      // Inward normal of the outer wall.
      double nx = 0.0, ny = 0.0;
      if (mid.y < 1e-6) ny = 1.0;
      if (mid.y > depth_ - 1e-6) ny = -1.0;
      if (mid.x < 1e-6) nx = 1.0;
      if (mid.x > width_ - 1e-6) nx = -1.0;
      const Point p{round2(mid.x + 0.12 * nx), round2(mid.y + 0.12 * ny)};
      const double width = round2(std::min(1.6, 0.8 * len));
      const Rect r{p.x - 0.5 * width - 0.1, p.y - 0.5 * width - 0.1, p.x + 0.5 * width + 0.1, p.y + 0.5 * width + 0.1};
      if (!clearOfPath(r, 0.3) || !clearOfFurniture(r, 0.05)) continue;
      heat_ += fmt::format(
          "  - {{kind: radiator, position: [{:.2f}, {:.2f}], elevation_m: 0.15, size_m: [{:.2f}, 0.1, 0.6], "
          "heading_deg: {:.0f}, surface_c: {:.0f}}}\n",
          p.x, p.y, width, std::atan2(ny, nx) * 180.0 / std::numbers::pi, rng_.uniform(38.0, 66.0));
      ++summary_.heat_sources;
    }
    // Things on and beside the furniture, and portable heaters.
    const int others = rng_.integer(1, 6);
    for (int n = 0, tries = 0; n < others && tries < 60; ++tries) {
      const std::size_t kind = rng_.weighted({2, 2, 1, 1.5, 1});
      if (kind <= 1 || kind == 3) {
        // computer beside / monitor or coffee machine on a desk or table
        if (furniture_.empty()) continue;
        const Box& b = furniture_[static_cast<std::size_t>(rng_.integer(0, static_cast<int>(furniture_.size()) - 1))];
        if (b.kind != "desk" && b.kind != "table") continue;
        const Point c = b.rect.centre();
        if (kind == 0) {
          heat_ += fmt::format(
              "  - {{kind: computer, position: [{:.2f}, {:.2f}], size_m: [0.2, 0.45, 0.45], surface_c: {:.0f}}}\n",
              round2(b.rect.x0 + 0.2), round2(c.y), rng_.uniform(32.0, 42.0));
        } else if (kind == 1) {
          heat_ += fmt::format(
              "  - {{kind: monitor, position: [{:.2f}, {:.2f}], elevation_m: {:.2f}, size_m: [0.55, 0.05, 0.35], "
              "heading_deg: {}, surface_c: {:.0f}}}\n",
              c.x, c.y, b.height_m, rng_.integer(-180, 179), rng_.uniform(32.0, 40.0));
        } else {
          heat_ += fmt::format(
              "  - {{kind: coffee_machine, position: [{:.2f}, {:.2f}], elevation_m: {:.2f}, size_m: [0.3, 0.35, 0.4], "
              "surface_c: {:.0f}}}\n",
              c.x, c.y, b.height_m, rng_.uniform(60.0, 85.0));
        }
      } else {
        const auto& s = spaces_[static_cast<std::size_t>(rng_.integer(0, static_cast<int>(spaces_.size()) - 1))];
        const auto p = freeSpot(s, 0.4, 0.5);
        if (!p) continue;
        if (kind == 2) {
          heat_ += fmt::format(
              "  - {{kind: lamp, position: [{:.2f}, {:.2f}], elevation_m: {:.2f}, size_m: [0.3, 0.3, 0.25], "
              "surface_c: {:.0f}}}\n",
              p->x, p->y, rng_.uniform(1.1, 1.7), rng_.uniform(45.0, 90.0));
        } else {
          heat_ += fmt::format(
              "  - {{kind: heater, position: [{:.2f}, {:.2f}], size_m: [0.6, 0.2, 0.5], heading_deg: {}, "
              "surface_c: {:.0f}}}\n",
              p->x, p->y, rng_.integer(-180, 179), rng_.uniform(45.0, 75.0));
        }
      }
      ++summary_.heat_sources;
      ++n;
    }
  }

  /// A point on one of the space's wall faces, away from corners and
  /// entries, and the direction it faces (into the space), in degrees.
  std::optional<std::pair<Point, double>> onWallFace(const Space& s) {
    const Rect& r = s.rect;
    for (int t = 0; t < 20; ++t) {
      const int side = rng_.integer(0, 3);
      Point p;
      double facing = 0.0;
      if (side == 0 || side == 1) {
        if (r.width() < 1.6) continue;
        p.x = rng_.uniform(r.x0 + 0.6, r.x1 - 0.6);
        p.y = side == 0 ? r.y0 : r.y1;
        facing = side == 0 ? 90.0 : -90.0;
        // Not on an opening of the corridor wall.
        const bool corridor_face = std::fabs(p.y - s.corridor_y) < 1e-6;
        if (corridor_face && std::any_of(s.entries.begin(), s.entries.end(),
                                         [&](double x) { return std::fabs(x - p.x) < (s.hall ? 2.2 : 1.2); })) {
          continue;
        }
      } else {
        if (r.depth() < 1.6) continue;
        p.y = rng_.uniform(r.y0 + 0.6, r.y1 - 0.6);
        p.x = side == 2 ? r.x0 : r.x1;
        facing = side == 2 ? 0.0 : 180.0;
        // Partitions may have a door: keep signs off the middle of them.
        if (p.x > 0.0 && p.x < width_ && std::fabs(p.y - r.centre().y) < 0.3 * r.depth()) continue;
      }
      return std::pair{Point{round2(p.x), round2(p.y)}, facing};
    }
    return std::nullopt;
  }

  void placeSigns() {
    const int posters = rng_.integer(0, 3);
    for (int n = 0, tries = 0; n < posters && tries < 30; ++tries) {
      const auto& s = spaces_[static_cast<std::size_t>(rng_.integer(0, static_cast<int>(spaces_.size()) - 1))];
      const auto at = onWallFace(s);
      if (!at) continue;
      posters_ +=
          fmt::format("    - {{position: [{:.2f}, {:.2f}], height_m: {:.2f}, facing_deg: {:.0f}, width_m: {:.2f}}}\n",
                      at->first.x, at->first.y, rng_.uniform(1.2, 1.6), at->second, rng_.uniform(0.4, 0.9));
      ++summary_.posters;
      ++n;
    }
    const auto& classes = hazmatClassNames();
    const int signs = rng_.integer(3, 10);
    for (int n = 0, tries = 0; n < signs && tries < 60; ++tries) {
      const auto& s = spaces_[static_cast<std::size_t>(rng_.integer(0, static_cast<int>(spaces_.size()) - 1))];
      const auto at = onWallFace(s);
      if (!at) continue;
      signs_ += fmt::format(
          "  - {{class: {}, position: [{:.2f}, {:.2f}], height_m: {:.2f}, facing_deg: {:.0f}, size_m: {:.2f}}}\n",
          classes[static_cast<std::size_t>(rng_.integer(0, static_cast<int>(classes.size()) - 1))], at->first.x,
          at->first.y, rng_.uniform(0.9, 1.8), at->second, rng_.uniform(0.25, 0.4));
      ++summary_.hazmat_signs;
      ++n;
    }
  }

  std::string write() {
    static constexpr std::array<std::string_view, 4> kFloors{"tiles", "carpet", "concrete", "wood"};
    std::string y;
    y += fmt::format(
        "# Generated by usar-sim generate --seed {}: {:.1f} m x {:.1f} m, {} corridors, {} rooms, {} halls,\n"
        "# {} victims ({} partly hidden), {} heat sources, {} hazmat signs. Never edited by hand.\n",
        seed_, width_, depth_, summary_.corridors, summary_.rooms, summary_.halls, summary_.victims,
        summary_.hidden_victims, summary_.heat_sources, summary_.hazmat_signs);
    y += fmt::format("version: 1\nname: generated-{}\nseed: {}\n\nworld:\n", seed_, seed_);
    y += fmt::format("  floor: {}\n  ceiling: {{height_m: {:.2f}, material: plaster}}\n  ambient_c: {:.1f}\n",
                     kFloors[static_cast<std::size_t>(rng_.integer(0, 3))], wall_height_, rng_.uniform(12.0, 28.0));
    y += fmt::format("  lighting:\n    default_level: {:.2f}\n    areas:\n", rng_.uniform(0.4, 1.0));
    int areas = 0;
    for (const Space& s : spaces_) {
      if (!rng_.chance(0.3)) continue;
      const double level = rng_.chance(0.6) ? rng_.uniform(0.03, 0.3) : rng_.uniform(1.1, 1.5);
      y += fmt::format("      - {{min: [{:.2f}, {:.2f}], max: [{:.2f}, {:.2f}], level: {:.2f}}}\n", s.rect.x0,
                       s.rect.y0, s.rect.x1, s.rect.y1, level);
      ++areas;
    }
    // A dark stretch of corridor.
    if (areas == 0 || rng_.chance(0.5)) {
      const double cy = corridors_y_.front();
      const double x0 = round2(rng_.uniform(0.0, 0.6 * width_));
      y += fmt::format("      - {{min: [{:.2f}, {:.2f}], max: [{:.2f}, {:.2f}], level: {:.2f}}}\n", x0, cy,
                       round2(x0 + 0.3 * width_), cy + corridor_width_, rng_.uniform(0.02, 0.25));
    }
    y += "  walls:\n";
    for (const WallSpec& w : walls_) {
      y += fmt::format("    - {{from: [{:.2f}, {:.2f}], to: [{:.2f}, {:.2f}], height_m: {:.2f}, material: {}", w.from.x,
                       w.from.y, w.to.x, w.to.y, wall_height_, w.material);
      if (!w.openings.empty()) {
        y += ",\n       openings: [";
        for (std::size_t i = 0; i < w.openings.size(); ++i) {
          const OpeningSpec& o = w.openings[i];
          y += fmt::format("{}{{at_m: {:.2f}, width_m: {:.2f}", i > 0 ? ", " : "", o.at_m, o.width_m);
          if (o.height_m > 0.0) y += fmt::format(", height_m: {:.2f}", o.height_m);
          y += "}";
        }
        y += "]";
      }
      y += "}\n";
    }
    if (!furniture_.empty()) y += "  furniture:\n";
    for (const Box& b : furniture_) {
      y += fmt::format(
          "    - {{kind: {}, min: [{:.2f}, {:.2f}], max: [{:.2f}, {:.2f}], height_m: {:.2f}, material: {}}}\n", b.kind,
          b.rect.x0, b.rect.y0, b.rect.x1, b.rect.y1, b.height_m, b.material);
    }
    y += "\nrobot:\n  path:\n    closed: false\n    waypoints:\n";
    for (const Point& p : waypoints_) y += fmt::format("      - [{:.2f}, {:.2f}]\n", p.x, p.y);
    y += "  limits:\n    max_speed_m_s: 0.5\n    max_yaw_rate_rad_s: 0.8\n    max_acceleration_m_s2: 0.5\n"
         "    lookahead_m: 0.4\n";
    y += fmt::format("\nsensors:\n  laser:\n    noise: {{range_m: {:.3f}}}\n", rng_.uniform(0.005, 0.03));
    if (!victims_.empty()) y += "\nvictims:\n" + victims_;
    if (!heat_.empty()) y += "\nheat_sources:\n" + heat_;
    if (!signs_.empty()) y += "\nhazmat_signs:\n" + signs_;
    if (!posters_.empty() || !mannequins_.empty()) {
      y += "\nvisual_decoys:\n";
      if (!posters_.empty()) y += "  posters:\n" + posters_;
      if (!mannequins_.empty()) {
        y += "  mannequins:\n";
        // Indented one level further than the top-level lists.
        std::string indented;
        for (std::size_t start = 0; start < mannequins_.size();) {
          const std::size_t end = mannequins_.find('\n', start);
          indented += "  " + mannequins_.substr(start, end - start + 1);
          start = end + 1;
        }
        y += indented;
      }
    }
    return y;
  }

  std::uint64_t seed_;
  Sampler rng_;
  double width_{0.0}, depth_{0.0}, corridor_width_{2.0}, wall_height_{2.7};
  std::string_view outer_material_{"concrete"};
  std::vector<double> corridors_y_, corridors_x_;
  std::vector<WallSpec> walls_;
  std::vector<Segment> windows_;
  std::vector<Space> spaces_;
  std::vector<Box> furniture_;
  std::vector<int> furniture_space_;  ///< the space of each piece, -1 for a corridor
  std::vector<Rect> occupied_;        ///< victims, mannequins and free-standing heat sources
  std::vector<Point> waypoints_;
  std::vector<Segment> legs_;
  std::string victims_, mannequins_, heat_, signs_, posters_;
  GeneratedSummary summary_;
};

}  // namespace

GeneratedScenario generateScenario(std::uint64_t seed) {
  return BuildingGenerator(seed).run();
}

}  // namespace usard::hal::sim
