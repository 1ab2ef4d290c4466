#include "usard/hal/sim/renderer.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>

namespace usard::hal::sim {
namespace {

constexpr float kNear = 0.05F;  // m: closer surfaces are clipped

inline std::uint32_t hash2(std::int32_t x, std::int32_t y) noexcept {
  std::uint32_t h = static_cast<std::uint32_t>(x) * 0x27d4eb2dU ^ static_cast<std::uint32_t>(y) * 0x165667b1U;
  h ^= h >> 15U;
  h *= 0x2c1b3c6dU;
  h ^= h >> 12U;
  h *= 0x297a2d39U;
  h ^= h >> 15U;
  return h;
}
inline float hashUnit(std::int32_t x, std::int32_t y) noexcept {
  return static_cast<float>(hash2(x, y) >> 8U) * (1.0F / 16777216.0F);
}
// Without SSE4.1 (the x86-64 baseline) std::floor is slow; truncation and a fix-up is not.
inline std::int32_t floorInt(float v) noexcept {
  const auto i = static_cast<std::int32_t>(v);
  return i - static_cast<std::int32_t>(v < static_cast<float>(i));
}
inline float fract(float v) noexcept {
  return v - static_cast<float>(floorInt(v));
}

/// Smooth value noise in [0, 1] with one lattice cell per unit, from a
/// precomputed tile (16 x 16 cells, 16 texels per cell) so a texture lookup
/// is one load. It repeats every 16 units.
class NoiseTile {
 public:
  static constexpr int kCells = 16, kTexelsPerCell = 16, kSize = kCells * kTexelsPerCell;
  NoiseTile() : texels_(static_cast<std::size_t>(kSize * kSize)) {
    for (int y = 0; y < kSize; ++y) {
      for (int x = 0; x < kSize; ++x) {
        const int cx = x / kTexelsPerCell, cy = y / kTexelsPerCell;
        float fx = static_cast<float>(x % kTexelsPerCell) / kTexelsPerCell;
        float fy = static_cast<float>(y % kTexelsPerCell) / kTexelsPerCell;
        fx = fx * fx * (3 - 2 * fx);
        fy = fy * fy * (3 - 2 * fy);
        auto at = [](int i, int j) { return hashUnit(i % kCells, j % kCells); };
        const float a = at(cx, cy), b = at(cx + 1, cy), c = at(cx, cy + 1), d = at(cx + 1, cy + 1);
        texels_[static_cast<std::size_t>(y * kSize + x)] =
            (a + (b - a) * fx) + ((c + (d - c) * fx) - (a + (b - a) * fx)) * fy;
      }
    }
  }
  float operator()(float x, float y) const noexcept {
    const auto ix = static_cast<std::uint32_t>(floorInt(x * kTexelsPerCell)) & (kSize - 1);
    const auto iy = static_cast<std::uint32_t>(floorInt(y * kTexelsPerCell)) & (kSize - 1);
    return texels_[iy * kSize + ix];
  }

 private:
  std::vector<float> texels_;
};

const NoiseTile& noiseTile() {
  static const NoiseTile tile;
  return tile;
}

inline float valueNoise(float x, float y) noexcept {
  return noiseTile()(x, y);
}

/// Linear light in [0, 1] to 8-bit (gamma 2), by table.
class GammaTable {
 public:
  static constexpr int kSteps = 2048;
  GammaTable() {
    for (int i = 0; i <= kSteps; ++i) {
      table_[static_cast<std::size_t>(i)] =
          static_cast<std::uint8_t>(std::sqrt(static_cast<float>(i) / kSteps) * 255.0F + 0.5F);
    }
  }
  std::uint8_t operator()(float v) const noexcept {
    const int i = static_cast<int>(std::clamp(v, 0.0F, 1.0F) * kSteps + 0.5F);
    return table_[static_cast<std::size_t>(i)];
  }

 private:
  std::array<std::uint8_t, kSteps + 1> table_{};
};

const GammaTable& gammaTable() {
  static const GammaTable table;
  return table;
}

inline LinearRgb mix(const LinearRgb& a, const LinearRgb& b, float t) noexcept {
  return {a.r + (b.r - a.r) * t, a.g + (b.g - a.g) * t, a.b + (b.b - a.b) * t};
}
inline LinearRgb scale(const LinearRgb& a, float k) noexcept {
  return {a.r * k, a.g * k, a.b * k};
}

/// The surface colour at texture coordinates (s, t).
[[gnu::always_inline]] inline LinearRgb albedoAt(const Scene& scene, const SurfaceMaterial& m, float s,
                                                 float t) noexcept {
  switch (m.texture) {
    case SurfaceTexture::kPlain: return m.albedo;
    case SurfaceTexture::kPlaster:
      return scale(m.albedo, 0.9F + 0.08F * valueNoise(s * 5, t * 5) + 0.05F * valueNoise(s * 90, t * 90));
    case SurfaceTexture::kWood:
    case SurfaceTexture::kPlywood: {
      const float warp = m.texture == SurfaceTexture::kWood ? 1.5F : 0.5F;
      const float grain = fract(s / m.texture_scale_m + warp * valueNoise(s * 0.8F, t * 9.0F));
      LinearRgb c = mix(m.albedo2, m.albedo, 0.4F + 0.6F * std::fabs(2 * grain - 1));
      const float seam = m.texture == SurfaceTexture::kWood ? 0.15F : 1.22F;
      if (fract(t / seam) < (m.texture == SurfaceTexture::kWood ? 0.03F : 0.006F)) c = scale(c, 0.55F);
      return c;
    }
    case SurfaceTexture::kTiles: {
      const float u = s / m.texture_scale_m, v = t / m.texture_scale_m;
      if (fract(u) < 0.03F || fract(v) < 0.03F) return m.albedo2;
      const float tile = 0.92F + 0.12F * hashUnit(floorInt(u), floorInt(v));
      return scale(m.albedo, tile * (0.94F + 0.1F * valueNoise(s * 40, t * 40)));
    }
    case SurfaceTexture::kMetal: return scale(m.albedo, 0.85F + 0.2F * hashUnit(floorInt(t * 400), 7));
    case SurfaceTexture::kGlass: {
      LinearRgb c = mix(m.albedo2, m.albedo, std::clamp(t / 2.5F, 0.0F, 1.0F));
      if (fract((s + 0.6F * t) * 0.5F) < 0.08F) c = scale(c, 1.8F);
      return c;
    }
    case SurfaceTexture::kCarpet: return scale(m.albedo, 0.75F + 0.5F * valueNoise(s * 120, t * 120));
    case SurfaceTexture::kConcrete:
      return scale(m.albedo,
                   0.8F + 0.25F * valueNoise(s * 3, t * 3) + 0.1F * hashUnit(floorInt(s * 200), floorInt(t * 200)));
    case SurfaceTexture::kStripes: return fract(s / m.texture_scale_m) < 0.5F ? m.albedo : m.albedo2;
    case SurfaceTexture::kChecks:
      return ((floorInt(s / m.texture_scale_m) + floorInt(t / m.texture_scale_m)) & 1) != 0 ? m.albedo : m.albedo2;
    case SurfaceTexture::kImage: {
      const SceneImage& img = scene.images()[static_cast<std::size_t>(m.image)];
      const int x = std::clamp(static_cast<int>(s * static_cast<float>(img.width)), 0, img.width - 1);
      const int y = std::clamp(static_cast<int>(t * static_cast<float>(img.height)), 0, img.height - 1);
      return img.pixels[static_cast<std::size_t>(y * img.width + x)];
    }
  }
  return m.albedo;
}

/// xorshift32: fast, deterministic pixel noise.
struct PixelNoise {
  std::uint32_t state;
  float next() noexcept {  // about N(0, 1): the sum of two uniforms, scaled
    state ^= state << 13U;
    state ^= state >> 17U;
    state ^= state << 5U;
    const float a = static_cast<float>(state & 0xFFFFU) * (1.0F / 65536.0F);
    const float b = static_cast<float>(state >> 16U) * (1.0F / 65536.0F);
    return (a + b - 1.0F) * 2.449F;
  }
};

/// What the deferred shading pass needs about the surface at a pixel.
struct SurfacePoint {
  Eigen::Vector3f world;
  Eigen::Vector3f normal;  ///< facing the camera
  float s{0}, t{0};
  const SurfaceMaterial* material{nullptr};
  float facing{1};  ///< cosine between the normal and the view ray
};

[[gnu::always_inline]] inline bool surfaceAt(const Scene& scene, std::uint32_t prim, float depth,
                                             const Eigen::Vector3f& ray_world, float inv_ray_length,
                                             const Eigen::Vector3f& camera, SurfacePoint& out) noexcept {
  if (prim == SceneRenderer::kNoPrimitive) return false;
  out.world = camera + ray_world * depth;
  const auto& polygons = scene.polygons();
  if (prim < polygons.size()) {
    const ScenePolygon& p = polygons[prim];
    out.normal = p.normal;
    const Eigen::Vector3f rel = out.world - p.origin;
    out.s = rel.dot(p.u_axis);
    out.t = rel.dot(p.v_axis);
    out.material = &scene.materials()[p.material];
  } else {
    const SceneEllipsoid& e = scene.ellipsoids()[prim - polygons.size()];
    const Eigen::Vector3f q = (e.axes.transpose() * (out.world - e.centre)).cwiseQuotient(e.radii);
    out.normal = (e.axes * q.cwiseQuotient(e.radii)).normalized();
    out.s = q.x() * e.radii.x();
    out.t = q.y() * e.radii.y() + q.z() * e.radii.z();
    out.material = &scene.materials()[e.material];
  }
  float cosine = -out.normal.dot(ray_world) * inv_ray_length;
  if (cosine < 0) {  // two-sided: the side the camera sees
    out.normal = -out.normal;
    cosine = -cosine;
  }
  out.facing = cosine;
  return true;
}

}  // namespace

CameraIntrinsics CameraIntrinsics::fromModel(const worldmodel::CameraModel& model, int width, int height) {
  const worldmodel::CameraModel at_size = model.scaledTo(width, height);
  CameraIntrinsics c;
  c.width = width;
  c.height = height;
  c.fx = static_cast<float>(at_size.fx);
  c.fy = static_cast<float>(at_size.fy);
  c.cx = static_cast<float>(at_size.cx);
  c.cy = static_cast<float>(at_size.cy);
  return c;
}

CameraIntrinsics CameraIntrinsics::fromHorizontalFov(int width, int height, double hfov_rad) {
  CameraIntrinsics c;
  c.width = width;
  c.height = height;
  c.fx = static_cast<float>(width / 2.0 / std::tan(hfov_rad / 2.0));
  c.fy = c.fx;
  c.cx = static_cast<float>(width / 2.0);
  c.cy = static_cast<float>(height / 2.0);
  return c;
}

CameraPose CameraPose::fromSensorFrame(const Eigen::Isometry3d& world_from_sensor) {
  Eigen::Matrix3d optical_in_sensor;  // columns: optical x (right), y (down), z (forward)
  optical_in_sensor << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  CameraPose p;
  p.world_from_camera = (world_from_sensor.linear() * optical_in_sensor).cast<float>();
  p.position = world_from_sensor.translation().cast<float>();
  return p;
}

SceneRenderer::SceneRenderer(const CameraIntrinsics& intrinsics, int supersample)
    : output_(intrinsics), render_(intrinsics), supersample_(std::max(1, supersample)) {
  const auto k = static_cast<float>(supersample_);
  render_.width = intrinsics.width * supersample_;
  render_.height = intrinsics.height * supersample_;
  render_.fx = intrinsics.fx * k;
  render_.fy = intrinsics.fy * k;
  render_.cx = intrinsics.cx * k;
  render_.cy = intrinsics.cy * k;
  const auto n = static_cast<std::size_t>(render_.width) * static_cast<std::size_t>(render_.height);
  depth_.resize(n);
  primitive_.resize(n);
  linear_.resize(3 * n);
  // A pixel's ray (xn, yn, 1) keeps its length under any rotation: one table for every pose.
  inv_ray_length_.resize(n);
  for (int y = 0; y < render_.height; ++y) {
    for (int x = 0; x < render_.width; ++x) {
      const float xn = (static_cast<float>(x) + 0.5F - render_.cx) / render_.fx;
      const float yn = (static_cast<float>(y) + 0.5F - render_.cy) / render_.fy;
      inv_ray_length_[static_cast<std::size_t>(y * render_.width + x)] = 1.0F / std::sqrt(xn * xn + yn * yn + 1.0F);
    }
  }
  row_.resize(3 * static_cast<std::size_t>(render_.width) + 3);
}

void SceneRenderer::rasterize(const Scene& scene, const CameraPose& pose, int only_object) noexcept {
  pose_ = pose;
  camera_from_world_ = pose.world_from_camera.transpose();
  std::fill(depth_.begin(), depth_.end(), std::numeric_limits<float>::infinity());
  std::fill(primitive_.begin(), primitive_.end(), kNoPrimitive);
  rasterizePolygons(scene, only_object);
  rasterizeEllipsoids(scene, only_object);
}

void SceneRenderer::rasterizePolygons(const Scene& scene, int only_object) noexcept {
  const CameraIntrinsics& k = render_;
  const int w = k.width, h = k.height;
  const auto& polygons = scene.polygons();
  for (std::size_t index = 0; index < polygons.size(); ++index) {
    const ScenePolygon& poly = polygons[index];
    if (only_object >= 0 && poly.object != only_object) continue;
    // Into the camera frame, then clipped against the near plane.
    Eigen::Vector3f in[4];
    for (int i = 0; i < poly.vertex_count; ++i) in[i] = camera_from_world_ * (poly.vertices[i] - pose_.position);
    Eigen::Vector3f clipped[8];
    int n = 0;
    for (int i = 0; i < poly.vertex_count; ++i) {
      const Eigen::Vector3f& a = in[i];
      const Eigen::Vector3f& b = in[(i + 1) % poly.vertex_count];
      const bool a_in = a.z() >= kNear, b_in = b.z() >= kNear;
      if (a_in) clipped[n++] = a;
      if (a_in != b_in) clipped[n++] = a + (b - a) * ((kNear - a.z()) / (b.z() - a.z()));
    }
    if (n < 3) continue;
    float sx[8], sy[8];
    float ymin = 1e30F, ymax = -1e30F, xmin = 1e30F, xmax = -1e30F;
    for (int i = 0; i < n; ++i) {
      sx[i] = k.fx * clipped[i].x() / clipped[i].z() + k.cx;
      sy[i] = k.fy * clipped[i].y() / clipped[i].z() + k.cy;
      ymin = std::min(ymin, sy[i]);
      ymax = std::max(ymax, sy[i]);
      xmin = std::min(xmin, sx[i]);
      xmax = std::max(xmax, sx[i]);
    }
    if (xmax < 0 || xmin > static_cast<float>(w) || ymax < 0 || ymin > static_cast<float>(h)) continue;
    // The plane in the camera frame: nc . P = dc; along a pixel's ray P = Z (xn, yn, 1).
    const Eigen::Vector3f nc = camera_from_world_ * poly.normal;
    const float dc = poly.offset - poly.normal.dot(pose_.position);
    if (std::fabs(dc) < 1e-6F) continue;  // seen edge-on
    const int y0 = std::max(0, static_cast<int>(std::ceil(ymin - 0.5F)));
    const int y1 = std::min(h - 1, static_cast<int>(std::ceil(ymax - 0.5F)) - 1);
    const auto id = static_cast<std::uint32_t>(index);
    for (int y = y0; y <= y1; ++y) {
      const float yc = static_cast<float>(y) + 0.5F;
      float xl = 1e30F, xr = -1e30F;
      for (int i = 0; i < n; ++i) {
        const int j = (i + 1) % n;
        const float ya = sy[i], yb = sy[j];
        if ((ya <= yc && yc < yb) || (yb <= yc && yc < ya)) {
          const float x = sx[i] + (yc - ya) * (sx[j] - sx[i]) / (yb - ya);
          xl = std::min(xl, x);
          xr = std::max(xr, x);
        }
      }
      if (xl > xr) continue;
      const int x0 = std::max(0, static_cast<int>(std::ceil(xl - 0.5F)));
      const int x1 = std::min(w - 1, static_cast<int>(std::ceil(xr - 0.5F)) - 1);
      if (x0 > x1) continue;
      const float yn = (yc - k.cy) / k.fy;
      const float row_term = nc.y() * yn + nc.z();
      const float dx = nc.x() / k.fx;
      float den = nc.x() * ((static_cast<float>(x0) + 0.5F - k.cx) / k.fx) + row_term;
      float* depth = depth_.data() + static_cast<std::ptrdiff_t>(y) * w;
      std::uint32_t* prim = primitive_.data() + static_cast<std::ptrdiff_t>(y) * w;
      for (int x = x0; x <= x1; ++x, den += dx) {
        const float z = dc / den;
        if (z > 0 && z < depth[x]) {
          depth[x] = z;
          prim[x] = id;
        }
      }
    }
  }
}

void SceneRenderer::rasterizeEllipsoids(const Scene& scene, int only_object) noexcept {
  const CameraIntrinsics& k = render_;
  const int w = k.width, h = k.height;
  const auto base = static_cast<std::uint32_t>(scene.polygons().size());
  const auto& ellipsoids = scene.ellipsoids();
  for (std::size_t index = 0; index < ellipsoids.size(); ++index) {
    const SceneEllipsoid& e = ellipsoids[index];
    if (only_object >= 0 && e.object != only_object) continue;
    const Eigen::Vector3f c = camera_from_world_ * (e.centre - pose_.position);
    const float r = e.bound_radius;
    if (c.z() + r < kNear) continue;
    int x0 = 0, x1 = w - 1, y0 = 0, y1 = h - 1;
    if (c.z() - r > kNear) {  // the bounding sphere's screen box
      const float zn = c.z() - r, zf = c.z() + r;
      const float xa = std::min((c.x() - r) / zn, (c.x() - r) / zf), xb = std::max((c.x() + r) / zn, (c.x() + r) / zf);
      const float ya = std::min((c.y() - r) / zn, (c.y() - r) / zf), yb = std::max((c.y() + r) / zn, (c.y() + r) / zf);
      x0 = std::max(0, static_cast<int>(std::floor(k.fx * xa + k.cx)));
      x1 = std::min(w - 1, static_cast<int>(std::ceil(k.fx * xb + k.cx)));
      y0 = std::max(0, static_cast<int>(std::floor(k.fy * ya + k.cy)));
      y1 = std::min(h - 1, static_cast<int>(std::ceil(k.fy * yb + k.cy)));
      if (x0 > x1 || y0 > y1) continue;
    }
    // In unit-sphere coordinates: o + Z d with d linear in the pixel.
    const Eigen::Vector3f inv_r = e.radii.cwiseInverse();
    const Eigen::Matrix3f m = inv_r.asDiagonal() * (e.axes.transpose() * pose_.world_from_camera);
    const Eigen::Vector3f o = -(m * c);
    const float oo = o.squaredNorm() - 1.0F;
    const Eigen::Vector3f dcol = m.col(0) / k.fx;
    const auto id = base + static_cast<std::uint32_t>(index);
    for (int y = y0; y <= y1; ++y) {
      const float yn = (static_cast<float>(y) + 0.5F - k.cy) / k.fy;
      Eigen::Vector3f d = m.col(0) * ((static_cast<float>(x0) + 0.5F - k.cx) / k.fx) + m.col(1) * yn + m.col(2);
      float* depth = depth_.data() + static_cast<std::ptrdiff_t>(y) * w;
      std::uint32_t* prim = primitive_.data() + static_cast<std::ptrdiff_t>(y) * w;
      for (int x = x0; x <= x1; ++x, d += dcol) {
        const float a = d.squaredNorm(), b = o.dot(d);
        const float disc = b * b - a * oo;
        if (disc < 0) continue;
        const float z = (-b - std::sqrt(disc)) / a;
        if (z > kNear && z < depth[x]) {
          depth[x] = z;
          prim[x] = id;
        }
      }
    }
  }
}

void SceneRenderer::shadeVisual(const Scene& scene, const VisualFrameSettings& settings, std::uint8_t* rgb,
                                std::size_t stride) noexcept {
  const CameraIntrinsics& k = render_;
  const int w = k.width, h = k.height;
  const Eigen::Matrix3f& R = pose_.world_from_camera;
  const Eigen::Vector3f ray_dx = R.col(0) / k.fx;
  for (int y = 0; y < h; ++y) {
    const float yn = (static_cast<float>(y) + 0.5F - k.cy) / k.fy;
    Eigen::Vector3f ray = R * Eigen::Vector3f((0.5F - k.cx) / k.fx, yn, 1.0F);
    for (int x = 0; x < w; ++x, ray += ray_dx) {
      const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x);
      float* out = linear_.data() + 3 * i;
      SurfacePoint sp;
      if (!surfaceAt(scene, primitive_[i], depth_[i], ray, inv_ray_length_[i], pose_.position, sp)) {
        out[0] = out[1] = out[2] = 0;
        continue;
      }
      const LinearRgb albedo = albedoAt(scene, *sp.material, sp.s, sp.t);
      // Ceiling light from above, softer on walls, plus the robot's own lamp.
      const float nz = sp.normal.z();
      const float from_above = nz >= 0 ? 0.6F + 0.4F * nz : 0.6F + 0.2F * nz;
      const float range = depth_[i];
      const float lamp = 0.35F * sp.facing / (1.0F + range * range * (1.0F / 9.0F));
      const float light = (scene.lightLevel(sp.world.x(), sp.world.y()) * from_above + lamp) * settings.gain;
      out[0] = albedo.r * light;
      out[1] = albedo.g * light;
      out[2] = albedo.b * light;
    }
  }
  // Motion blur: a box filter along the rows, as long as the image moved during the exposure.
  const int blur = static_cast<int>(std::lround(settings.blur_px));
  if (blur >= 2) {
    for (int y = 0; y < h; ++y) {
      float* line = linear_.data() + 3 * static_cast<std::size_t>(y) * static_cast<std::size_t>(w);
      // Prefix sums, then each pixel the mean of the `blur` pixels around it.
      row_[0] = row_[1] = row_[2] = 0;
      for (int x = 0; x < w; ++x) {
        for (int c = 0; c < 3; ++c) row_[3 * (x + 1) + c] = row_[3 * x + c] + line[3 * x + c];
      }
      const int half = blur / 2;
      for (int x = 0; x < w; ++x) {
        const int a = std::max(0, x - half), b = std::min(w, x - half + blur);
        const float inv_n = 1.0F / static_cast<float>(b - a);
        for (int c = 0; c < 3; ++c) line[3 * x + c] = (row_[3 * b + c] - row_[3 * a + c]) * inv_n;
      }
    }
  }
  // Down to the output resolution, with sensor noise, then to sRGB bytes.
  PixelNoise noise{settings.noise_seed == 0 ? 1U : settings.noise_seed};
  const GammaTable& gamma = gammaTable();
  const int s = supersample_;
  const float inv = 1.0F / static_cast<float>(s * s);
  // Read noise grows with the gain; shot noise with the square root of the signal.
  const float read = settings.noise_sigma * std::sqrt(std::max(settings.gain, 0.1F));
  const float shot = 0.012F * std::sqrt(std::max(settings.gain, 0.1F));
  for (int y = 0; y < output_.height; ++y) {
    std::uint8_t* dst = rgb + static_cast<std::size_t>(y) * stride;
    for (int x = 0; x < output_.width; ++x) {
      float c[3] = {0, 0, 0};
      for (int dy = 0; dy < s; ++dy) {
        const float* src = linear_.data() + 3 * (static_cast<std::size_t>(y * s + dy) * static_cast<std::size_t>(w) +
                                                 static_cast<std::size_t>(x * s));
        for (int dx = 0; dx < s; ++dx) {
          for (int ch = 0; ch < 3; ++ch) c[ch] += src[3 * dx + ch];
        }
      }
      const float luma = std::max(0.0F, (c[0] + 2 * c[1] + c[2]) * 0.25F * inv);
      const float n = (read + shot * std::sqrt(luma)) * noise.next();
      const std::uint32_t bits = noise.state;  // a little colour noise per channel from the same draw
      for (int ch = 0; ch < 3; ++ch) {
        const float chroma =
            (static_cast<float>((bits >> (10U * static_cast<unsigned>(ch))) & 1023U) - 511.5F) * (0.5F / 512.0F) * read;
        dst[3 * x + ch] = gamma(c[ch] * inv + n + chroma);
      }
    }
  }
}

void SceneRenderer::shadeThermal(const Scene& scene, const ThermalFrameSettings& settings, std::uint16_t* ck,
                                 std::size_t stride_px) noexcept {
  const CameraIntrinsics& k = render_;
  const int w = k.width, h = k.height;
  const Eigen::Matrix3f& R = pose_.world_from_camera;
  const auto ambient = static_cast<float>(scene.ambientCelsius());
  for (int y = 0; y < h; ++y) {
    const float yn = (static_cast<float>(y) + 0.5F - k.cy) / k.fy;
    for (int x = 0; x < w; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x);
      const Eigen::Vector3f ray = R * Eigen::Vector3f((static_cast<float>(x) + 0.5F - k.cx) / k.fx, yn, 1.0F);
      SurfacePoint sp;
      if (!surfaceAt(scene, primitive_[i], depth_[i], ray, inv_ray_length_[i], pose_.position, sp)) {
        linear_[i] = ambient;
        continue;
      }
      const SurfaceMaterial& m = *sp.material;
      const float surface = m.temperature_c + m.temperature_gradient_c_per_m * (sp.world.z() - 1.2F);
      // Emissivity falls at grazing angles, where the surface reflects the room instead.
      const float g = 1.0F - sp.facing;
      const float emissivity = 0.97F - 0.45F * g * g * g;
      linear_[i] = surface * emissivity + ambient * (1.0F - emissivity);
    }
  }
  // Supersampled pixels averaged down, then the lens's blur (a 3x3 binomial kernel).
  const int s = supersample_;
  const int ow = output_.width, oh = output_.height;
  float* small = linear_.data() + static_cast<std::size_t>(w) * static_cast<std::size_t>(h);  // second third
  const float inv = 1.0F / static_cast<float>(s * s);
  for (int y = 0; y < oh; ++y) {
    for (int x = 0; x < ow; ++x) {
      float sum = 0;
      for (int dy = 0; dy < s; ++dy) {
        for (int dx = 0; dx < s; ++dx) {
          sum += linear_[static_cast<std::size_t>(y * s + dy) * static_cast<std::size_t>(w) +
                         static_cast<std::size_t>(x * s + dx)];
        }
      }
      small[y * ow + x] = sum * inv;
    }
  }
  PixelNoise noise{settings.noise_seed == 0 ? 1U : settings.noise_seed};
  for (int y = 0; y < oh; ++y) {
    for (int x = 0; x < ow; ++x) {
      float sum = 0, weight = 0;
      for (int dy = -1; dy <= 1; ++dy) {
        const int yy = y + dy;
        if (yy < 0 || yy >= oh) continue;
        for (int dx = -1; dx <= 1; ++dx) {
          const int xx = x + dx;
          if (xx < 0 || xx >= ow) continue;
          const float wgt = static_cast<float>((2 - std::abs(dx)) * (2 - std::abs(dy)));
          sum += small[yy * ow + xx] * wgt;
          weight += wgt;
        }
      }
      float t = sum / weight + settings.noise_celsius * noise.next();
      if (settings.column_offsets_c != nullptr) t += (*settings.column_offsets_c)[static_cast<std::size_t>(x)];
      const float kelvin100 = std::clamp((t + 273.15F) * 100.0F, 0.0F, 65535.0F);
      ck[static_cast<std::size_t>(y) * stride_px + static_cast<std::size_t>(x)] =
          static_cast<std::uint16_t>(kelvin100 + 0.5F);
    }
  }
}

void SceneRenderer::objectBuffer(const Scene& scene, std::vector<std::uint16_t>& out) const {
  out.resize(primitive_.size());
  const auto np = scene.polygons().size();
  for (std::size_t i = 0; i < primitive_.size(); ++i) {
    const std::uint32_t p = primitive_[i];
    out[i] = p == kNoPrimitive ? 0 : (p < np ? scene.polygons()[p].object : scene.ellipsoids()[p - np].object);
  }
}

void SceneRenderer::upperBodyBuffer(const Scene& scene, std::vector<std::uint8_t>& out) const {
  out.resize(primitive_.size());
  const auto np = scene.polygons().size();
  for (std::size_t i = 0; i < primitive_.size(); ++i) {
    const std::uint32_t p = primitive_[i];
    out[i] = p != kNoPrimitive && p >= np && scene.ellipsoids()[p - np].upper_body ? 1 : 0;
  }
}

}  // namespace usard::hal::sim
