#include "usard/daemon/poi_report.hpp"

#include <ctime>

#include <fmt/format.h>

namespace usard::daemon {
namespace {

std::string clean(const std::string& text) {
  std::string out;
  for (const char c : text) out += (c == ',' || c == '"' || c == '\n' || c == '\r') ? ' ' : c;
  return out;
}

std::string utc(std::chrono::system_clock::time_point t, const char* format) {
  const std::time_t tt = std::chrono::system_clock::to_time_t(t);
  std::tm tm{};
  ::gmtime_r(&tt, &tm);
  char buf[32];
  return std::strftime(buf, sizeof buf, format, &tm) > 0 ? std::string(buf) : std::string();
}

}  // namespace

std::string poisCsv(const PoiReportHeader& header, std::span<const Poi> pois) {
  std::string out = "\"pois\"\n\"1.2\"\n";
  out += fmt::format("\"{}\"\n\"{}\"\n\"{}\"\n\"{}\"\n\"{}\"\n\n", clean(header.team), clean(header.country),
                     utc(header.written, "%Y-%m-%d"), utc(header.written, "%H:%M:%S"), clean(header.mission));
  out += "id,time,text,x,y,z,robot,mode,type\n";
  for (const Poi& p : pois) {
    out += fmt::format("{},{},{},{:.2f},{:.2f},{:.2f},{},{},{}\n", p.id, utc(p.time, "%H:%M:%S"), clean(p.text), p.x_m,
                       p.y_m, p.z_m, clean(p.robot), p.mode, clean(p.type));
  }
  return out;
}

}  // namespace usard::daemon
