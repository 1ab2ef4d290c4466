#pragma once

// Images hung on the simulated walls: procedurally drawn DOT/UN hazmat
// placards and posters of people (visual decoys), or image files.

#include <cstdint>
#include <string>

#include "usard/core/error.hpp"
#include "usard/hal/sim/scene.hpp"

namespace usard::hal::sim {

/// A placard of the class, `size` pixels square: the diamond with its
/// background colours, border, symbol, text and class number. Pixels outside
/// the diamond are white (the polygon that shows it is the diamond itself).
SceneImage drawHazmatPlacard(HazmatClass hazmat, int size);

/// A poster showing a person in front of a plain background, different per seed.
SceneImage drawPersonPoster(std::uint64_t seed, int width, int height);

/// An image file (PNG, JPEG, ...) as linear RGB.
Expected<SceneImage> loadSignImage(const std::string& path);

/// The class number printed at a placard's bottom corner ("2", "5.1", ...).
std::string_view hazmatClassNumber(HazmatClass hazmat) noexcept;

}  // namespace usard::hal::sim
