#include "usard/hal/sim/scene.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "usard/hal/sim/sign_images.hpp"

namespace usard::hal::sim {
namespace {

constexpr double kLightCell = 0.25;  // m

LinearRgb rgb(double r, double g, double b) {
  return {static_cast<float>(r), static_cast<float>(g), static_cast<float>(b)};
}
LinearRgb rgb(const Colour& c) {
  return rgb(c.r, c.g, c.b);
}

Eigen::Vector3f toFloat(const Eigen::Vector3d& v) {
  return v.cast<float>();
}

/// An orthonormal frame whose first axis is `along` and whose third axis is
/// as close to `forward` as possible.
Eigen::Matrix3d frameAlong(const Eigen::Vector3d& along, const Eigen::Vector3d& forward) {
  const Eigen::Vector3d a = along.normalized();
  Eigen::Vector3d f = forward - forward.dot(a) * a;
  if (f.norm() < 1e-6) f = a.unitOrthogonal();
  f.normalize();
  Eigen::Matrix3d m;
  m.col(0) = a;
  m.col(1) = f.cross(a);
  m.col(2) = f;
  return m;
}

}  // namespace

std::string_view objectKindName(ObjectKind kind) noexcept {
  switch (kind) {
    case ObjectKind::kVictim: return "victim";
    case ObjectKind::kMannequin: return "mannequin";
    case ObjectKind::kHeatSource: return "heat_source";
    case ObjectKind::kHazmatSign: return "hazmat_sign";
    case ObjectKind::kPoster: return "poster";
    default: return "structure";
  }
}

SurfaceMaterial surfaceMaterial(Material m, double ambient_c) {
  SurfaceMaterial s;
  s.temperature_c = static_cast<float>(ambient_c);
  switch (m) {
    case Material::kPlaster:
      s.albedo = rgb(0.62, 0.60, 0.55);
      s.texture = SurfaceTexture::kPlaster;
      s.temperature_gradient_c_per_m = 0.6F;
      s.laser_reflectivity = 0.9F;
      break;
    case Material::kWood:
      s.albedo = rgb(0.36, 0.20, 0.09);
      s.albedo2 = rgb(0.25, 0.13, 0.05);
      s.texture = SurfaceTexture::kWood;
      s.texture_scale_m = 0.05F;
      s.laser_reflectivity = 0.5F;
      break;
    case Material::kTiles:
      s.albedo = rgb(0.45, 0.44, 0.42);
      s.albedo2 = rgb(0.18, 0.18, 0.17);
      s.texture = SurfaceTexture::kTiles;
      s.texture_scale_m = 0.4F;
      s.temperature_c -= 1.0F;
      s.laser_reflectivity = 0.6F;
      break;
    case Material::kMetal:
      s.albedo = rgb(0.40, 0.42, 0.45);
      s.texture = SurfaceTexture::kMetal;
      s.laser_reflectivity = 0.95F;
      break;
    case Material::kGlass:
      s.albedo = rgb(0.05, 0.08, 0.11);
      s.albedo2 = rgb(0.20, 0.26, 0.32);
      s.texture = SurfaceTexture::kGlass;
      s.temperature_c -= 4.0F;  // opaque in the LWIR: it shows the colder outside
      s.laser_transparent = true;
      s.laser_reflectivity = 0.05F;
      break;
    case Material::kPlywood:
      s.albedo = rgb(0.58, 0.42, 0.24);
      s.albedo2 = rgb(0.46, 0.31, 0.16);
      s.texture = SurfaceTexture::kPlywood;
      s.texture_scale_m = 0.12F;
      s.laser_reflectivity = 0.7F;
      break;
    case Material::kCarpet:
      s.albedo = rgb(0.12, 0.13, 0.17);
      s.texture = SurfaceTexture::kCarpet;
      s.temperature_c -= 0.5F;
      s.laser_reflectivity = 0.15F;
      break;
    case Material::kConcrete:
      s.albedo = rgb(0.30, 0.30, 0.29);
      s.texture = SurfaceTexture::kConcrete;
      s.temperature_c -= 1.5F;
      s.laser_reflectivity = 0.6F;
      break;
  }
  return s;
}

std::uint16_t Scene::addMaterial(const SurfaceMaterial& m) {
  materials_.push_back(m);
  return static_cast<std::uint16_t>(materials_.size() - 1);
}

void Scene::addQuad(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1, const Eigen::Vector3d& p2,
                    const Eigen::Vector3d& p3, std::uint16_t material, std::uint16_t object,
                    const Eigen::Vector3d& origin, const Eigen::Vector3d& u_axis, const Eigen::Vector3d& v_axis) {
  ScenePolygon q;
  q.vertices = {toFloat(p0), toFloat(p1), toFloat(p2), toFloat(p3)};
  q.vertex_count = 4;
  Eigen::Vector3d n = (p1 - p0).cross(p3 - p0);
  if (n.norm() < 1e-12) n = (p2 - p1).cross(p3 - p1);
  n.normalize();
  q.normal = toFloat(n);
  q.offset = static_cast<float>(n.dot(p0));
  q.origin = toFloat(origin);
  q.u_axis = toFloat(u_axis);
  q.v_axis = toFloat(v_axis);
  q.material = material;
  q.object = object;
  polygons_.push_back(q);
}

void Scene::addBox(const Eigen::Vector2d& centre, double heading, const Eigen::Vector3d& size, double z0,
                   std::uint16_t material, std::uint16_t object, bool with_bottom) {
  const Eigen::Vector2d fwd(std::cos(heading), std::sin(heading));  // depth axis
  const Eigen::Vector2d side(-fwd.y(), fwd.x());                    // width axis
  const double hw = size.x() / 2, hd = size.y() / 2, z1 = z0 + size.z();
  Eigen::Vector2d c[4] = {centre - side * hw - fwd * hd, centre + side * hw - fwd * hd, centre + side * hw + fwd * hd,
                          centre - side * hw + fwd * hd};
  auto at = [](const Eigen::Vector2d& p, double z) { return Eigen::Vector3d(p.x(), p.y(), z); };
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector2d& a = c[i];
    const Eigen::Vector2d& b = c[(i + 1) % 4];
    const Eigen::Vector2d e = (b - a).normalized();
    addQuad(at(a, z0), at(b, z0), at(b, z1), at(a, z1), material, object, at(a, z0), at(e, 0), {0, 0, 1});
    laser_segments_.push_back({a, b, static_cast<float>(z0), static_cast<float>(z1), material});
    if (materials_[material].texture == SurfaceTexture::kMetal) metal_.push_back({a, b, 8.0});
  }
  addQuad(at(c[0], z1), at(c[1], z1), at(c[2], z1), at(c[3], z1), material, object, at(c[0], z1), at(side, 0),
          at(fwd, 0));
  if (with_bottom) {
    addQuad(at(c[0], z0), at(c[3], z0), at(c[2], z0), at(c[1], z0), material, object, at(c[0], z0), at(side, 0),
            at(fwd, 0));
  }
}

void Scene::addFigure(const Figure& fig, ObjectKind kind, double ambient_c) {
  const double H = fig.height_m;
  const double wb = fig.build == Build::kSlim ? 0.85 : (fig.build == Build::kHeavy ? 1.25 : 1.0);
  const auto object = static_cast<std::uint16_t>(objects_.size());

  // One material per body surface; mannequins are plastic at room temperature.
  const double skin_c = fig.heated ? fig.skin_c : ambient_c;
  const double cloth_c = fig.heated ? fig.clothing_c : ambient_c;
  auto material = [&](const LinearRgb& c, SurfaceTexture tex, double temp_c, float reflect) {
    SurfaceMaterial m;
    m.albedo = c;
    m.albedo2 = {c.r * 0.35F + 0.25F, c.g * 0.35F + 0.25F, c.b * 0.35F + 0.25F};
    m.texture = tex;
    m.texture_scale_m = 0.07F;
    m.temperature_c = static_cast<float>(temp_c);
    m.laser_reflectivity = reflect;
    return addMaterial(m);
  };
  const SurfaceTexture cloth_tex = fig.texture == ClothingTexture::kStriped   ? SurfaceTexture::kStripes
                                   : fig.texture == ClothingTexture::kChecked ? SurfaceTexture::kChecks
                                                                              : SurfaceTexture::kPlain;
  auto brightness = [](const Colour& c) { return static_cast<float>(std::clamp((c.r + c.g + c.b) / 1.5, 0.05, 1.0)); };
  const std::uint16_t skin = material(rgb(fig.skin), SurfaceTexture::kPlain, skin_c, 0.6F);
  const std::uint16_t hair = material(rgb(fig.hair), SurfaceTexture::kPlain, (skin_c + cloth_c) / 2, 0.2F);
  const std::uint16_t upper = material(rgb(fig.upper), cloth_tex, cloth_c, brightness(fig.upper));
  const std::uint16_t lower = material(rgb(fig.lower), SurfaceTexture::kPlain, cloth_c, brightness(fig.lower));
  const std::uint16_t shoe = material(rgb(0.03, 0.03, 0.03), SurfaceTexture::kPlain, (cloth_c + ambient_c) / 2, 0.1F);

  struct Part {
    Eigen::Vector3d centre;
    Eigen::Matrix3d axes;
    Eigen::Vector3d radii;
    std::uint16_t material;
    bool upper_body;
  };
  std::vector<Part> parts;
  const Eigen::Vector3d forward(1, 0, 0);
  // A limb between two joints, `r` thick; it overlaps its neighbours a little.
  auto limb = [&](const Eigen::Vector3d& a, const Eigen::Vector3d& b, double r, std::uint16_t m, bool ub) {
    const double half = (b - a).norm() / 2 + 0.4 * r;
    parts.push_back({(a + b) / 2, frameAlong(b - a, forward), {half, r, r}, m, ub});
  };

  // Joints in the body frame (x forward, y left, z up; origin on the floor
  // under the pelvis), after Drillis and Contini's segment proportions.
  Eigen::Vector3d pelvis, torso_axis;
  struct Side {
    Eigen::Vector3d hip, knee, ankle, toe, shoulder, elbow, wrist, hand;
  } sides[2];
  const bool sitting = fig.posture == Posture::kSitting;
  if (sitting) {
    pelvis = {0, 0, 0.07 * H};
    torso_axis = Eigen::Vector3d(-std::sin(0.17), 0, std::cos(0.17));
  } else {
    pelvis = {0, 0, 0.53 * H};
    torso_axis = {0, 0, 1};
  }
  const Eigen::Matrix3d torso = frameAlong(torso_axis, forward);  // col0 along the spine, col1 left, col2 forward
  auto onTorso = [&](double along, double left, double fwd) {
    return pelvis + torso.col(0) * along + torso.col(1) * left + torso.col(2) * fwd;
  };
  for (int s = 0; s < 2; ++s) {
    const double y = s == 0 ? 1.0 : -1.0;
    Side& d = sides[s];
    d.shoulder = onTorso(0.288 * H, y * 0.10 * H * wb, 0);
    d.hip = onTorso(0, y * 0.06 * H * wb, 0);
    if (sitting) {
      d.knee = {0.245 * H, y * 0.065 * H * wb, 0.10 * H};
      d.ankle = {0.49 * H, y * 0.07 * H * wb, 0.045 * H};
      d.toe = d.ankle + Eigen::Vector3d(0.03 * H, 0, 0.09 * H);
      d.elbow = {-0.04 * H, y * (0.10 * H * wb + 0.04 * H), 0.19 * H};
      d.wrist = {0.06 * H, y * (0.10 * H * wb + 0.05 * H), 0.07 * H};
      d.hand = {0.12 * H, y * (0.10 * H * wb + 0.05 * H), 0.035 * H};
    } else {
      d.knee = {0, y * 0.055 * H * wb, 0.285 * H};
      d.ankle = {-0.01 * H, y * 0.05 * H * wb, 0.039 * H};
      d.toe = {0.09 * H, y * 0.05 * H * wb, 0.015 * H};
      d.elbow = {0.01 * H, y * (0.10 * H * wb + 0.02 * H), 0.63 * H};
      d.wrist = {0.03 * H, y * (0.10 * H * wb + 0.025 * H), 0.485 * H};
      d.hand = {0.035 * H, y * (0.10 * H * wb + 0.025 * H), 0.40 * H};
    }
  }
  auto torsoPart = [&](double along, double fwd, Eigen::Vector3d radii, std::uint16_t m, bool ub) {
    parts.push_back({onTorso(along, 0, fwd), torso, radii, m, ub});
  };
  torsoPart(0.405 * H, 0.0, {0.066 * H, 0.045 * H, 0.057 * H}, skin, true);            // head
  torsoPart(0.425 * H, -0.01 * H, {0.056 * H, 0.048 * H, 0.056 * H}, hair, true);      // hair
  torsoPart(0.318 * H, 0.0, {0.030 * H, 0.028 * H, 0.028 * H}, skin, true);            // neck
  torsoPart(0.205 * H, 0.0, {0.105 * H, 0.12 * H * wb, 0.066 * H * wb}, upper, true);  // chest
  torsoPart(0.09 * H, 0.0, {0.065 * H, 0.10 * H * wb, 0.062 * H * wb}, upper, false);  // abdomen
  torsoPart(0.0, 0.0, {0.06 * H, 0.105 * H * wb, 0.064 * H * wb}, lower, false);       // pelvis
  for (const Side& d : sides) {
    limb(d.shoulder, d.elbow, 0.030 * H * wb, upper, true);
    limb(d.elbow, d.wrist, 0.023 * H * wb, upper, false);
    limb(d.wrist, d.hand, 0.019 * H, skin, false);
    limb(d.hip, d.knee, 0.047 * H * wb, lower, false);
    limb(d.knee, d.ankle, 0.033 * H * wb, lower, false);
    limb(d.ankle, d.toe, 0.026 * H, shoe, false);
  }
  if (fig.posture == Posture::kLying) {
    // On the back, head towards +x: (x, y, z) -> (z, -y, x), then lifted so the back rests on the floor.
    Eigen::Matrix3d lie;
    lie << 0, 0, 1, 0, -1, 0, 1, 0, 0;
    for (Part& p : parts) {
      p.centre = lie * (p.centre - pelvis) + Eigen::Vector3d(0, 0, 0.068 * H * wb);
      p.axes = lie * p.axes;
    }
  }

  // Into the world: rotate by the heading about the pelvis.
  const double c = std::cos(fig.heading_rad), s = std::sin(fig.heading_rad);
  Eigen::Matrix3d yaw;
  yaw << c, -s, 0, s, c, 0, 0, 0, 1;
  const Eigen::Vector3d origin(fig.position.x(), fig.position.y(), 0);
  Eigen::Vector3d chest_world{0, 0, 0}, head_world{0, 0, 0};
  for (std::size_t i = 0; i < parts.size(); ++i) {
    const Part& p = parts[i];
    SceneEllipsoid e;
    e.centre = toFloat(origin + yaw * p.centre);
    e.axes = (yaw * p.axes).cast<float>();
    e.radii = toFloat(p.radii);
    e.bound_radius = static_cast<float>(p.radii.maxCoeff());
    e.material = p.material;
    e.object = object;
    e.upper_body = p.upper_body;
    ellipsoids_.push_back(e);
    if (i == 0) head_world = origin + yaw * p.centre;
    if (i == 3) chest_world = origin + yaw * p.centre;
  }

  static const char* kPostures[] = {"standing", "sitting", "lying"};
  SceneObject obj;
  obj.kind = kind;
  obj.id = fig.id;
  obj.label = kPostures[static_cast<int>(fig.posture)];
  obj.position = chest_world;
  obj.head = head_world;
  obj.heading_rad = fig.heading_rad;
  obj.height_m = H;
  obj.temperature_c = skin_c;
  objects_.push_back(obj);
}

void Scene::addWallSign(const WallSign& sign, ObjectKind kind, const std::string& label, SceneImage image,
                        bool diamond) {
  const auto object = static_cast<std::uint16_t>(objects_.size());
  images_.push_back(std::move(image));
  SurfaceMaterial m;
  m.albedo = {1, 1, 1};
  m.texture = SurfaceTexture::kImage;
  m.image = static_cast<std::int32_t>(images_.size() - 1);
  m.temperature_c = static_cast<float>(ambient_c_);
  const std::uint16_t material = addMaterial(m);

  // Hung 5 mm proud of the wall so it wins the depth test.
  const Eigen::Vector3d normal(std::cos(sign.facing_rad), std::sin(sign.facing_rad), 0);
  const Eigen::Vector3d right(-normal.y(), normal.x(), 0);  // to the right of a viewer facing the sign
  const Eigen::Vector3d up(0, 0, 1);
  const Eigen::Vector3d centre = Eigen::Vector3d(sign.position.x(), sign.position.y(), sign.height_m) + 0.005 * normal;
  const double w = sign.size_m, h = sign.size_m * (diamond ? 1.0 : sign.aspect);
  const Eigen::Vector3d top_left = centre - right * (w / 2) + up * (h / 2);
  const Eigen::Vector3d u = right / w, v = -up / h;  // [0, 1] across the image
  if (diamond) {
    // A placard is a square on its corner: the polygon is the diamond.
    addQuad(centre + up * (h / 2), centre + right * (w / 2), centre - up * (h / 2), centre - right * (w / 2), material,
            object, top_left, u, v);
  } else {
    addQuad(top_left, top_left + right * w, top_left + right * w - up * h, top_left - up * h, material, object,
            top_left, u, v);
  }
  SceneObject obj;
  obj.kind = kind;
  obj.id = sign.id;
  obj.label = label;
  obj.position = centre;
  obj.heading_rad = sign.facing_rad;
  obj.height_m = h;
  obj.temperature_c = ambient_c_;
  objects_.push_back(obj);
}

void Scene::buildLightGrid(const Scenario& sc) {
  light_cols_ = std::max(1, static_cast<int>(std::ceil(bounds_.sizes().x() / kLightCell)) + 1);
  light_rows_ = std::max(1, static_cast<int>(std::ceil(bounds_.sizes().y() / kLightCell)) + 1);
  light_.assign(static_cast<std::size_t>(light_cols_) * static_cast<std::size_t>(light_rows_),
                static_cast<float>(sc.default_light));
  for (int r = 0; r < light_rows_; ++r) {
    for (int c = 0; c < light_cols_; ++c) {
      const Eigen::Vector2d p = bounds_.min() + Eigen::Vector2d(c, r) * kLightCell;
      for (const auto& area : sc.lighting) {
        if ((p.array() >= area.min.array()).all() && (p.array() <= area.max.array()).all()) {
          light_[static_cast<std::size_t>(r * light_cols_ + c)] = static_cast<float>(area.level);
        }
      }
    }
  }
  // Light spills over area borders: two box-blur passes soften them to about a metre.
  for (int pass = 0; pass < 2; ++pass) {
    std::vector<float> out(light_.size());
    for (int r = 0; r < light_rows_; ++r) {
      for (int c = 0; c < light_cols_; ++c) {
        float sum = 0;
        int n = 0;
        for (int dr = -1; dr <= 1; ++dr) {
          for (int dc = -1; dc <= 1; ++dc) {
            const int rr = r + dr, cc = c + dc;
            if (rr < 0 || cc < 0 || rr >= light_rows_ || cc >= light_cols_) continue;
            sum += light_[static_cast<std::size_t>(rr * light_cols_ + cc)];
            ++n;
          }
        }
        out[static_cast<std::size_t>(r * light_cols_ + c)] = sum / static_cast<float>(n);
      }
    }
    light_ = std::move(out);
  }
  light_origin_x_ = static_cast<float>(bounds_.min().x());
  light_origin_y_ = static_cast<float>(bounds_.min().y());
  lookup_cols_ = static_cast<int>(std::ceil(bounds_.sizes().x() * kLightLookupPerMetre)) + 1;
  lookup_rows_ = static_cast<int>(std::ceil(bounds_.sizes().y() * kLightLookupPerMetre)) + 1;
  lookup_.resize(static_cast<std::size_t>(lookup_cols_) * static_cast<std::size_t>(lookup_rows_));
  for (int r = 0; r < lookup_rows_; ++r) {
    for (int c = 0; c < lookup_cols_; ++c) {
      lookup_[static_cast<std::size_t>(r * lookup_cols_ + c)] =
          smoothLight(light_origin_x_ + (static_cast<float>(c) + 0.5F) / kLightLookupPerMetre,
                      light_origin_y_ + (static_cast<float>(r) + 0.5F) / kLightLookupPerMetre);
    }
  }
}

float Scene::smoothLight(float x, float y) const noexcept {
  const float fx = std::clamp((x - static_cast<float>(bounds_.min().x())) / static_cast<float>(kLightCell), 0.0F,
                              static_cast<float>(light_cols_ - 1));
  const float fy = std::clamp((y - static_cast<float>(bounds_.min().y())) / static_cast<float>(kLightCell), 0.0F,
                              static_cast<float>(light_rows_ - 1));
  const int c0 = std::min(static_cast<int>(fx), light_cols_ - 1), r0 = std::min(static_cast<int>(fy), light_rows_ - 1);
  const int c1 = std::min(c0 + 1, light_cols_ - 1), r1 = std::min(r0 + 1, light_rows_ - 1);
  const float ax = fx - static_cast<float>(c0), ay = fy - static_cast<float>(r0);
  auto at = [&](int r, int c) { return light_[static_cast<std::size_t>(r * light_cols_ + c)]; };
  return (at(r0, c0) * (1 - ax) + at(r0, c1) * ax) * (1 - ay) + (at(r1, c0) * (1 - ax) + at(r1, c1) * ax) * ay;
}

Expected<Scene> Scene::build(const Scenario& sc) {
  Scene scene;
  scene.ambient_c_ = sc.ambient_c;
  scene.objects_.push_back({});  // 0: the building
  scene.objects_[0].id = "structure";

  Eigen::AlignedBox2d bounds;
  double top = 0;
  for (const auto& w : sc.walls) {
    bounds.extend(w.from);
    bounds.extend(w.to);
    top = std::max(top, w.height_m);
  }
  for (const auto& f : sc.furniture) {
    bounds.extend(f.min);
    bounds.extend(f.max);
  }
  if (bounds.isEmpty()) bounds.extend(Eigen::Vector2d(0, 0));
  scene.bounds_ = Eigen::AlignedBox2d(bounds.min() - Eigen::Vector2d(1, 1), bounds.max() + Eigen::Vector2d(1, 1));
  scene.ceiling_m_ = sc.ceiling_height_m > 0 ? sc.ceiling_height_m : std::max(top, 2.0);
  scene.buildLightGrid(sc);

  std::uint16_t material_of[8];
  for (int m = 0; m < 8; ++m)
    material_of[m] = scene.addMaterial(surfaceMaterial(static_cast<Material>(m), sc.ambient_c));

  // Floor and ceiling: one quad each over the bounds.
  const Eigen::Vector2d lo = scene.bounds_.min(), hi = scene.bounds_.max();
  const double ch = scene.ceiling_m_;
  scene.addQuad({lo.x(), lo.y(), 0}, {hi.x(), lo.y(), 0}, {hi.x(), hi.y(), 0}, {lo.x(), hi.y(), 0},
                material_of[static_cast<int>(sc.floor)], 0, {0, 0, 0}, {1, 0, 0}, {0, 1, 0});
  scene.addQuad({lo.x(), lo.y(), ch}, {lo.x(), hi.y(), ch}, {hi.x(), hi.y(), ch}, {hi.x(), lo.y(), ch},
                material_of[static_cast<int>(sc.ceiling)], 0, {0, 0, 0}, {1, 0, 0}, {0, 1, 0});

  for (const auto& w : sc.walls) {
    const std::uint16_t m = material_of[static_cast<int>(w.material)];
    const Eigen::Vector2d dir = (w.to - w.from).normalized();
    const double length = (w.to - w.from).norm();
    auto at = [&](double s, double z) {
      const Eigen::Vector2d p = w.from + dir * s;
      return Eigen::Vector3d(p.x(), p.y(), z);
    };
    auto piece = [&](double s0, double s1, double z0, double z1) {
      if (s1 - s0 < 1e-6 || z1 - z0 < 1e-6) return;
      scene.addQuad(at(s0, z0), at(s1, z0), at(s1, z1), at(s0, z1), m, 0, at(0, 0), {dir.x(), dir.y(), 0}, {0, 0, 1});
      scene.laser_segments_.push_back(
          {w.from + dir * s0, w.from + dir * s1, static_cast<float>(z0), static_cast<float>(z1), m});
      if (w.material == Material::kMetal) scene.metal_.push_back({w.from + dir * s0, w.from + dir * s1, 5.0});
    };
    double s = 0;
    for (const auto& o : w.openings) {
      piece(s, o.at_m, 0, w.height_m);
      piece(o.at_m, o.at_m + o.width_m, o.height_m, w.height_m);  // the lintel
      s = o.at_m + o.width_m;
    }
    piece(s, length, 0, w.height_m);
  }
  for (const auto& f : sc.furniture) {
    const Eigen::Vector2d centre = (f.min + f.max) / 2, size = f.max - f.min;
    // Heading pi/2 makes the box's width run along x and its depth along y.
    scene.addBox(centre, std::numbers::pi / 2, {size.x(), size.y(), f.height_m}, 0,
                 material_of[static_cast<int>(f.material)], 0, false);
  }

  for (const auto& h : sc.heat_sources) {
    static const char* kKinds[] = {"radiator", "computer", "monitor", "lamp", "heater", "coffee_machine"};
    SurfaceMaterial m;
    m.temperature_c = static_cast<float>(h.surface_c);
    switch (h.kind) {
      case HeatSourceKind::kRadiator:
        m.albedo = rgb(0.75, 0.75, 0.72);
        m.albedo2 = rgb(0.45, 0.45, 0.43);
        m.texture = SurfaceTexture::kStripes;
        m.texture_scale_m = 0.05F;
        break;
      case HeatSourceKind::kComputer:
        m.albedo = rgb(0.05, 0.05, 0.06);
        m.texture = SurfaceTexture::kMetal;
        break;
      case HeatSourceKind::kMonitor:
        m.albedo = rgb(0.02, 0.02, 0.025);
        m.laser_reflectivity = 0.05F;
        break;
      case HeatSourceKind::kLamp: m.albedo = rgb(0.85, 0.80, 0.60); break;
      case HeatSourceKind::kHeater:
        m.albedo = rgb(0.35, 0.33, 0.30);
        m.texture = SurfaceTexture::kMetal;
        break;
      case HeatSourceKind::kCoffeeMachine:
        m.albedo = rgb(0.08, 0.08, 0.08);
        m.albedo2 = rgb(0.5, 0.5, 0.52);
        m.texture = SurfaceTexture::kMetal;
        break;
    }
    const auto object = static_cast<std::uint16_t>(scene.objects_.size());
    scene.addBox(h.position, h.heading_rad, h.size_m, h.elevation_m, scene.addMaterial(m), object, h.elevation_m > 0);
    if (h.kind == HeatSourceKind::kLamp && h.elevation_m > 0.05) {
      // A floor lamp's pole, warm only near the shade.
      SurfaceMaterial pole = surfaceMaterial(Material::kMetal, sc.ambient_c);
      pole.temperature_c = static_cast<float>(sc.ambient_c + 3.0);
      scene.addBox(h.position, h.heading_rad, {0.03, 0.03, h.elevation_m}, 0, scene.addMaterial(pole), object, false);
      scene.addBox(h.position, h.heading_rad, {0.3, 0.3, 0.02}, 0, scene.addMaterial(pole), object, false);
    }
    SceneObject obj;
    obj.kind = ObjectKind::kHeatSource;
    obj.id = h.id;
    obj.label = kKinds[static_cast<int>(h.kind)];
    obj.position = {h.position.x(), h.position.y(), h.elevation_m + h.size_m.z() / 2};
    obj.heading_rad = h.heading_rad;
    obj.height_m = h.size_m.z();
    obj.temperature_c = h.surface_c;
    scene.objects_.push_back(obj);
  }

  for (const auto& v : sc.victims) scene.addFigure(v, ObjectKind::kVictim, sc.ambient_c);
  for (const auto& v : sc.mannequins) scene.addFigure(v, ObjectKind::kMannequin, sc.ambient_c);

  for (const auto& h : sc.hazmat_signs) {
    SceneImage image;
    if (!h.sign.image_file.empty()) {
      auto loaded = loadSignImage(h.sign.image_file);
      if (!loaded) return fail(loaded.error());
      image = std::move(*loaded);
    } else {
      image = drawHazmatPlacard(h.hazmat, 192);
    }
    scene.addWallSign(h.sign, ObjectKind::kHazmatSign,
                      std::string(hazmatClassNames()[static_cast<std::size_t>(h.hazmat)]), std::move(image), true);
  }
  for (std::size_t i = 0; i < sc.posters.size(); ++i) {
    const auto& p = sc.posters[i];
    SceneImage image;
    if (!p.image_file.empty()) {
      auto loaded = loadSignImage(p.image_file);
      if (!loaded) return fail(loaded.error());
      image = std::move(*loaded);
    } else {
      image = drawPersonPoster(sc.seed * 31 + i, 128, static_cast<int>(128 * p.aspect));
    }
    scene.addWallSign(p, ObjectKind::kPoster, "person picture", std::move(image), false);
  }
  return scene;
}

double Scene::intersect(const SceneEllipsoid& e, const Eigen::Vector3d& origin, const Eigen::Vector3d& dir) noexcept {
  // In the ellipsoid's unit-sphere coordinates the test is |o + t d| = 1.
  const Eigen::Matrix3d axes = e.axes.cast<double>();
  const Eigen::Vector3d inv_r = e.radii.cast<double>().cwiseInverse();
  const Eigen::Vector3d o = (axes.transpose() * (origin - e.centre.cast<double>())).cwiseProduct(inv_r);
  const Eigen::Vector3d d = (axes.transpose() * dir).cwiseProduct(inv_r);
  const double a = d.squaredNorm(), b = o.dot(d), c = o.squaredNorm() - 1.0;
  const double disc = b * b - a * c;
  if (disc < 0 || a <= 0) return std::numeric_limits<double>::infinity();
  const double t = (-b - std::sqrt(disc)) / a;
  return t > 0 ? t : std::numeric_limits<double>::infinity();
}

LaserHit Scene::castLaserRay(const Eigen::Vector2d& origin, double z, double angle_rad,
                             double max_range) const noexcept {
  const Eigen::Vector2d dir(std::cos(angle_rad), std::sin(angle_rad));
  LaserHit best;
  for (const auto& s : laser_segments_) {
    if (z < s.z_min || z > s.z_max || materials_[s.material].laser_transparent) continue;
    const Eigen::Vector2d e = s.b - s.a;
    const double denom = dir.x() * e.y() - dir.y() * e.x();
    if (std::fabs(denom) < 1e-12) continue;  // parallel
    const Eigen::Vector2d d = s.a - origin;
    const double t = (d.x() * e.y() - d.y() * e.x()) / denom;
    const double u = (d.x() * dir.y() - d.y() * dir.x()) / denom;
    if (t > 0.0 && u >= 0.0 && u <= 1.0 && t < best.range) best = {t, s.material, 0};
  }
  const Eigen::Vector3d o3(origin.x(), origin.y(), z), d3(dir.x(), dir.y(), 0);
  for (const auto& e : ellipsoids_) {
    if (std::fabs(z - e.centre.z()) > e.bound_radius) continue;
    const double t = intersect(e, o3, d3);
    if (t < best.range) best = {t, e.material, e.object};
  }
  if (best.range > max_range) best = {};
  return best;
}

Eigen::Vector2d Scene::magneticDisturbance(const Eigen::Vector2d& p) const noexcept {
  // Each metal surface pulls the field towards itself, falling off with the cube of the distance.
  Eigen::Vector2d field(0, 0);
  for (const auto& m : metal_) {
    const Eigen::Vector2d e = m.b - m.a;
    const double u = std::clamp((p - m.a).dot(e) / std::max(e.squaredNorm(), 1e-12), 0.0, 1.0);
    const Eigen::Vector2d toward = m.a + u * e - p;
    const double d = toward.norm();
    if (d < 1e-6) continue;
    const double scale = 0.5 / (0.5 + d);
    field += toward / d * (m.strength_ut * scale * scale * scale);
  }
  return field;
}

}  // namespace usard::hal::sim
