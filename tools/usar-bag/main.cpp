// usar-bag: what is in a ROS1 bag, as usard's replay sees it, and whether
// two recordings hold the same samples.
//
//   usar-bag info FILE       topics, types, message counts, time span, the
//                            recording header of a usard recording
//   usar-bag diff A B        exit 0 when every sample message (all topics but
//                            /usard/recording) has the same bytes and bag time

#include <cstdio>
#include <string>

#include <fmt/format.h>
#include <CLI/CLI.hpp>

#include "usard/hal/replay/bag_file.hpp"

namespace {

constexpr int kExitDiffer = 1;
constexpr int kExitError = 2;

int info(const std::string& path) {
  auto summary = usard::hal::replay::summarizeBag(path);
  if (!summary) {
    fmt::print(stderr, "usar-bag: {}\n", summary.error().message);
    return kExitError;
  }
  const double span = static_cast<double>(summary->end_ns - summary->begin_ns) * 1e-9;
  fmt::print("{}: {} topics over {:.3f} s\n", path, summary->topics.size(), span);
  for (const auto& t : summary->topics) fmt::print("  {:<32} {:<28} {:>8} messages\n", t.name, t.datatype, t.messages);
  if (summary->recording) {
    const auto& r = *summary->recording;
    fmt::print("usard recording: {} clock, offset {} ns, start {} ns\n  {}\n", r.simulated ? "simulated" : "monotonic",
               r.clock_offset_ns, r.start_ns, r.description);
  } else {
    fmt::print("not a usard recording: replay time 0 is bag time {:.9f}\n",
               static_cast<double>(summary->replay_offset_ns) * 1e-9);
  }
  return 0;
}

int diff(const std::string& a, const std::string& b) {
  auto differences = usard::hal::replay::diffBags(a, b);
  if (!differences) {
    fmt::print(stderr, "usar-bag: {}\n", differences.error().message);
    return kExitError;
  }
  if (differences->empty()) {
    fmt::print("same samples\n");
    return 0;
  }
  for (const auto& d : *differences) fmt::print("{}\n", d);
  return kExitDiffer;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App cli{"usar-bag: inspect and compare ROS1 bags (usard recordings)"};
  cli.require_subcommand(1);
  std::string path, a, b;
  auto* info_cmd = cli.add_subcommand("info", "topics, counts and the recording header");
  info_cmd->add_option("file", path, "the bag")->required();
  auto* diff_cmd = cli.add_subcommand("diff", "compare the samples of two bags (exit 0: same, 1: differ)");
  diff_cmd->add_option("a", a, "first bag")->required();
  diff_cmd->add_option("b", b, "second bag")->required();
  try {
    cli.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = cli.exit(e);
    return rc == 0 ? 0 : kExitError;
  }
  if (info_cmd->parsed()) return info(path);
  return diff(a, b);
}
