// pois.csv in the RoboCup "pois" 1.2 layout.

#include <gtest/gtest.h>

#include <sstream>
#include <string>
#include <vector>

#include "usard/daemon/poi_report.hpp"

namespace usard::daemon {
namespace {

TEST(PoiReport, HasTheRoboCupHeaderAndOneRowPerObject) {
  using std::chrono::system_clock;
  const system_clock::time_point written = system_clock::from_time_t(1797932800);  // 2026-12-22 09:46:40 UTC
  const std::vector<Poi> pois{
      {3, written - std::chrono::seconds(100), "victim3", 1.234, -5.0, 0.456, "usard", 'A', "victim"},
      {8, written - std::chrono::seconds(10), "corrosive, class 8", 2.0, 3.0, 1.5, "usard", 'A', "hazmat"}};
  const std::string csv = poisCsv({"Team \"X\"", "DE", "run-1", written}, pois);
  std::istringstream in(csv);
  std::vector<std::string> lines;
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  ASSERT_EQ(lines.size(), 11U) << csv;
  EXPECT_EQ(lines[0], "\"pois\"");
  EXPECT_EQ(lines[1], "\"1.2\"");
  EXPECT_EQ(lines[2], "\"Team  X \"") << "quotes inside a field would break the quoting";
  EXPECT_EQ(lines[3], "\"DE\"");
  EXPECT_EQ(lines[4], "\"2026-12-22\"");
  EXPECT_EQ(lines[5], "\"09:46:40\"");
  EXPECT_EQ(lines[6], "\"run-1\"");
  EXPECT_EQ(lines[7], "");
  EXPECT_EQ(lines[8], "id,time,text,x,y,z,robot,mode,type");
  EXPECT_EQ(lines[9], "3,09:45:00,victim3,1.23,-5.00,0.46,usard,A,victim");
  EXPECT_EQ(lines[10], "8,09:46:30,corrosive  class 8,2.00,3.00,1.50,usard,A,hazmat") << "no comma inside a field";
}

}  // namespace
}  // namespace usard::daemon
