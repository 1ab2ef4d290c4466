#pragma once

// pois.csv: the RoboCup rescue "pois" 1.2 report that teams' code has
// written since 2016 (../shared/reference/ecosystem-and-reliability.md
// §1.3): seven quoted header lines, a blank line, then
// id,time,text,x,y,z,robot,mode,type with positions in metres in the map
// frame, the frame of map.tif, and the same numbers as the map's objects.

#include <chrono>
#include <cstdint>
#include <span>
#include <string>

namespace usard::daemon {

struct PoiReportHeader {
  std::string team;
  std::string country;
  std::string mission;  ///< the run's id
  std::chrono::system_clock::time_point written;
};

struct Poi {
  std::uint32_t id{0};
  std::chrono::system_clock::time_point time;  ///< when it was first seen
  std::string text;                            ///< the victim's id, a hazmat label
  double x_m{0}, y_m{0}, z_m{0};
  std::string robot;
  char mode{'A'};    ///< A: found autonomously, T: teleoperated
  std::string type;  ///< victim, hazmat
};

/// The whole file. Text fields lose their commas, quotes and line breaks.
std::string poisCsv(const PoiReportHeader& header, std::span<const Poi> pois);

}  // namespace usard::daemon
